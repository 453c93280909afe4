"""Live AI2-THOR adapter: the lazy import error and the pure mappings, with a fake controller."""

from __future__ import annotations

import builtins
import types

import numpy as np
import pytest

from gmn.data.vocabulary import load_vocabulary
from gmn.envs.thor import (
    ThorObjectNavEnv,
    detections_to_rows,
    make_controller,
    require_ai2thor,
    state_key_from_agent,
    thor_action,
    visible_categories,
)

VOCAB = load_vocabulary("ai2thor")


def test_missing_ai2thor_is_a_clear_error(monkeypatch):
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name.startswith("ai2thor"):
            raise ImportError("No module named 'ai2thor'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ImportError, match=r"gmn\[thor\]"):
        require_ai2thor()
    with pytest.raises(ImportError, match=r"gmn\[thor\]"):
        make_controller("FloorPlan1")


def test_state_key_from_agent():
    agent = {"position": {"x": -1.5000001, "y": 0.9, "z": 0.25}, "rotation": {"x": 0, "y": 89.9997, "z": 0}, "cameraHorizon": 30.0000}
    assert state_key_from_agent(agent) == "-1.50|0.25|90|30"
    agent["rotation"]["y"] = 359.99
    agent["position"]["x"] = -0.0001
    assert state_key_from_agent(agent) == "0.00|0.25|0|30"
    with pytest.raises(ValueError, match="agent metadata"):
        state_key_from_agent({"position": {}})


def test_visible_categories_needs_view_and_distance():
    objects = [
        {"objectType": "Fridge", "visible": True, "distance": 1.2},
        {"objectType": "Sink", "visible": True, "distance": 1.7},  # too far
        {"objectType": "Toaster", "visible": False, "distance": 0.5},  # not in view
        {"objectType": "Mug", "visible": True, "distance": 0.5},  # not in the vocabulary
    ]
    assert visible_categories(objects, VOCAB) == {"Fridge"}


def test_detections_to_rows():
    dets = [{"label": "Fridge", "score": 0.8, "box": (0, 0, 150, 300), "feature": np.ones(256)},
            {"label": 19, "score": 0.3, "box": (0.1, 0.1, 0.2, 0.2)}]
    rows = detections_to_rows(dets, VOCAB)
    assert rows.shape == (2, 264) and rows[0, 257] == 9 and rows[1, 257] == 19 and rows[0, 256] == pytest.approx(0.8)
    with pytest.raises(ValueError, match="label"):
        detections_to_rows([{"label": 23, "score": 1, "box": (0, 0, 1, 1)}], VOCAB)
    with pytest.raises(ValueError, match="not in vocabulary"):
        detections_to_rows([{"label": "Mug", "score": 1, "box": (0, 0, 1, 1)}], VOCAB)


def test_thor_actions():
    assert thor_action(0) == {"action": "MoveAhead", "moveMagnitude": 0.25}
    assert thor_action(2) == {"action": "RotateRight", "degrees": 45}
    assert thor_action(4) == {"action": "LookDown", "degrees": 30}
    assert thor_action(5) is None


class FakeController:
    """A one-corridor world: MoveAhead along +z; a Fridge becomes visible at z >= 0.5."""

    def __init__(self):
        self.calls = []

    def _event(self):
        z = self.z
        objects = [{"objectType": "Fridge", "visible": z >= 0.5, "distance": 1.0 - z}, {"objectType": "Sink", "visible": False, "distance": 3}]
        meta = {"agent": {"position": {"x": 0.0, "y": 0.9, "z": z}, "rotation": {"y": self.rot}, "cameraHorizon": self.hor},
                "objects": objects, "lastActionSuccess": True}
        return types.SimpleNamespace(metadata=meta, frame=np.zeros((300, 300, 3), np.uint8))

    def reset(self, scene):
        self.z, self.rot, self.hor = 0.0, 0, 0
        return self._event()

    def step(self, action):
        self.calls.append(action["action"])
        if action["action"] == "MoveAhead":
            self.z += 0.25
        elif action["action"] == "LookDown":
            self.hor += 30
        elif action["action"] == "LookUp":
            self.hor -= 30
        return self._event()


def test_env_with_fake_controller():
    ctrl = FakeController()
    resnet = lambda frame: np.full((512, 7, 7), 0.5, np.float32)  # noqa: E731
    detector = lambda frame: [{"label": "Fridge", "score": 0.9, "box": (30, 30, 90, 90), "feature": np.ones(256)}]  # noqa: E731
    env = ThorObjectNavEnv(ctrl, resnet, detector, scenes=["FloorPlan1"], max_steps=10)
    obs, info = env.reset(seed=0, options={"target": "Fridge"})
    assert obs in env.observation_space and obs["target"] == 8
    np.testing.assert_allclose(obs["det_boxes"][8], (0.1, 0.1, 0.3, 0.3), rtol=1e-6)
    assert info["state"] == "0.00|0.00|0|0" and info["room_type"] == "kitchen"
    _, r, *_ = env.step(3)  # LookUp at 0: refused without a simulator call
    assert r == pytest.approx(-0.01) and ctrl.calls == []
    _, r, *_ = env.step(0)
    assert r == pytest.approx(0.0)  # -0.01 + 0.01 for a MoveAhead that moved
    _, r, term, _, info = env.step(5)  # z = 0.25: Fridge not visible yet
    assert term and not info["success"]
    env.reset(options={"target": "Fridge"})
    env.step(0), env.step(0)
    _, r, term, _, info = env.step(5)
    assert term and info["success"] and r == 5.0 and info["path_length"] == 3
