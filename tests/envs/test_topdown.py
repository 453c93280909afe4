"""draw_topdown works from the offline format alone (with and without our metadata extras)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gmn.envs.topdown import PX_PER_M, draw_topdown


def _scene(tmp_path, with_meta: bool):
    grid = [{"x": x * 0.25, "y": 0.9, "z": z * 0.25} for x in range(-4, 5) for z in range(-4, 5)]
    (tmp_path / "grid.json").write_text(json.dumps(grid))
    objs = {"Bowl|+00.50|+00.90|+00.50": ["0.25|0.25|45|0"], "Plate|-00.75|+00.90|-00.50": ["-0.50|-0.50|225|0"]}
    (tmp_path / "visible_object_map_1.5.json").write_text(json.dumps(objs))
    if with_meta:
        meta = {"objects": [{"objectId": k, "objectType": k.split("|")[0],
                             "position": dict(zip("xyz", map(float, k.split("|")[1:])))} for k in objs],
                "room": {"bounds": [-1.25, -1.25, 1.25, 1.25], "notch": None},
                "furniture": [{"type": "table", "footprint": [0.3, 0.3, 0.9, 0.7]}]}
        (tmp_path / "metadata.json").write_text(json.dumps(meta))
    return tmp_path


@pytest.mark.parametrize("with_meta", [True, False])
def test_target_related_and_path_colours(tmp_path, with_meta):
    scene = _scene(tmp_path, with_meta)
    out = tmp_path / "map.png"
    img = draw_topdown(str(scene), target="Bowl", related={"Plate": 1.0},
                       path=["-1.00|-1.00|0|0", "-1.00|-0.75|0|0", "-0.75|-0.50|45|0"], out_png=str(out))
    assert img.dtype == np.uint8 and img.ndim == 3 and out.is_file()
    red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
    green = (img[..., 1] > 150) & (img[..., 0] < 60)
    blue = (img[..., 2] > 200) & (img[..., 0] < 60)
    assert red.sum() > 50 and green.sum() > 50 and blue.sum() > 50
    # The target's red disk is drawn at the Bowl's position (x right, z up).
    rows, cols = np.nonzero(red)
    x0 = -1.0 - 0.6 if not with_meta else -1.25 - 0.6
    assert abs(np.median(cols) / PX_PER_M + x0 - 0.5) < 0.2


def test_bad_scene_dir(tmp_path):
    with pytest.raises(ValueError, match="grid.json"):
        draw_topdown(str(tmp_path))
