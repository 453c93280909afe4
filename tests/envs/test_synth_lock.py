"""Two processes generating the same benchmark folder at once: one generates, the other waits."""

from __future__ import annotations

import json
import subprocess
import sys


def test_two_concurrent_first_uses_of_one_folder_do_not_collide(tmp_path):
    out = tmp_path / "bench"
    code = ("from gmn.envs.synth.generate import synth; "
            f"s = synth(out={str(out)!r}, scenes_per_type=1, room_types=['kitchen'], room_size=(2.0, 2.0), "
            "images=False, progress=False); print('GENERATED', len(s))")
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e[-2000:] for _, e in outs]
    generated = sorted(int(o.split("GENERATED")[1]) for o, _ in outs)
    assert generated == [0, 1]  # one process wrote the scene; the other waited and found it done
    assert json.loads((out / "splits.json").read_text())["train"] == ["FloorPlan1"]
    assert (out / "FloorPlan1" / "metadata.json").is_file()


def test_a_folder_caught_while_another_process_writes_its_marker_is_ours(tmp_path):
    # The race the concurrent test hit once: the first process has created the folder and its lock,
    # and is between writing the marker's temp file and renaming it; the second lists the folder then.
    from gmn.envs.synth.generate import LOCK, MARKER, claim_output_folder

    out = tmp_path / "bench"
    out.mkdir()
    (out / LOCK).touch()
    (out / f".{MARKER}.k2x9q1.tmp").write_text("{}")  # atomic_write_text's temp name (mkstemp's suffix)
    claim_output_folder(out)  # not refused as a foreign folder
    assert (out / MARKER).is_file()
