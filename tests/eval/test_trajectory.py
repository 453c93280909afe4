"""Trajectory pictures (PNG) and videos (MP4): recorded from real episodes, written, openable."""

from __future__ import annotations

import cv2
import numpy as np

from eval_helpers import tiny_module
from gmn.eval.evaluate import fixed_episodes, interleave
from gmn.eval.trajectory import heatmap_panel, record_trajectories, related_weights, relation_row, render_trajectories


def test_relation_row_and_heatmap():
    cats = ["A", "B", "C"]
    A = np.array([[1.0, 0.2, 0.9], [0.2, 1.0, 0.5], [0.9, 0.5, 1.0]], dtype=np.float32)
    assert relation_row(cats, A, "A") == [("C", 0.8999999761581421), ("B", 0.20000000298023224)]
    assert list(related_weights(cats, A, "B", top=1)) == ["C"]
    img = heatmap_panel(cats, A, "A", height=120)
    assert img.shape == (120, 230, 3) and img.dtype == np.uint8


def test_pictures_and_videos_of_real_episodes(eval_data, tmp_path):
    module = tiny_module(eval_data, tmp_path / "run", "--model.env.eval_max_steps", "6")
    episodes = interleave(fixed_episodes(str(eval_data), "test", 4, 0, "ai2thor"), 2)
    kwargs = module.env_kwargs("test", False)
    trajs = record_trajectories(module.policy, kwargs, episodes, greedy=False, seed=3)
    for tr, ep in zip(trajs, episodes):
        assert tr.states[0] == ep["start"]
        assert tr.actions[0] is None and all(a is not None for a in tr.actions[1:])
        assert len(tr.states) == tr.info["path_length"] + 1  # P counts actions: the start plus one state per action
        assert 2 <= len(tr.states) <= 7  # at most eval_max_steps actions

    records = render_trajectories(trajs, eval_data, tmp_path / "out", module.hparams["config"], video=True, fps=4)
    assert len(records) == 2
    for rec, tr in zip(records, trajs):
        img = cv2.imread(rec["png"])
        assert img is not None and img.shape[0] > 22 + 420 + 100 and img.shape[1] >= 420  # title + map + frames
        cap = cv2.VideoCapture(rec["mp4"])
        assert cap.isOpened()
        frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        ok, first = cap.read()
        cap.release()
        assert ok and first.shape[0] > 300
        assert frames == rec["frames"] == len(tr.states) + 4  # one per state + the held last frame (fps)
