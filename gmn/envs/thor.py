"""Live AI2-THOR adapter (optional extra ``pip install 'gmn[thor]'``).

Runs the same task as ``gmn/ObjectNav-v0`` in a running AI2-THOR controller and produces the same
observation dict (``gmn/observation.py``), with perception supplied by the user:

* ``resnet_fn(frame) -> (512, 7, 7)`` — e.g. the exported ResNet-18;
* ``detector_fn(frame) -> list of {"label": name or 1-based index, "score", "box", "feature"}``
  with ``box`` as (x1, y1, x2, y2) in pixels or normalised and ``feature`` of 256 floats.

The field's controller settings are kept: grid 0.25 m, 45° turns, 30° looks within horizons
{0, 30}, visibility distance 1.5 m. ``ai2thor`` is imported only when a controller is made, so
everything else here (the pure mapping functions) works and is tested without it.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gmn.data.vocabulary import Vocabulary, load_vocabulary
from gmn.envs.offline import DETECTION_COLUMNS, best_per_category, format_state_key
from gmn.data.scenes import room_type_from_name
from gmn.observation import ACTIONS, DET_FEATURE_DIM, DONE, RESNET_SHAPE, observation_space

INSTALL_HINT = "the live AI2-THOR adapter needs the optional extra: pip install 'gmn[thor]' (ai2thor>=5.0)"


def require_ai2thor():
    """Import ``ai2thor.controller`` or raise ImportError with the install command."""
    try:
        import ai2thor.controller as controller
    except ImportError as e:
        raise ImportError(INSTALL_HINT) from e
    return controller


def make_controller(scene: str, width: int = 300, height: int = 300, **kwargs):
    """An ``ai2thor.controller.Controller`` with the field's offline-data settings."""
    controller = require_ai2thor()
    settings = dict(gridSize=0.25, rotateStepDegrees=45, visibilityDistance=1.5, fieldOfView=90,
                    width=width, height=height, snapToGrid=True)
    settings.update(kwargs)
    return controller.Controller(scene=scene, **settings)


# ----------------------------------------------------------------------------------------------
# pure mappings (metadata -> the offline format's notions)


def state_key_from_agent(agent: dict, rotate_step: int = 45) -> str:
    """AI2-THOR ``event.metadata["agent"]`` -> the offline state key ``"x|z|rotation|horizon"``.

    Rotation is snapped to the nearest ``rotate_step`` (the simulator reports e.g. 89.9997)."""
    try:
        pos, rot, hor = agent["position"], agent["rotation"], agent["cameraHorizon"]
        x, z, yaw = float(pos["x"]), float(pos["z"]), float(rot["y"] if isinstance(rot, dict) else rot)
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"agent metadata {agent!r}: expected position {{x, z}}, rotation {{y}}, cameraHorizon") from None
    rotation = int(round(yaw / rotate_step)) * rotate_step % 360
    return format_state_key(x, z, rotation, int(round(float(hor))))


def visible_categories(objects: Sequence[dict], vocabulary: Vocabulary, max_distance: float = 1.5) -> frozenset[str]:
    """Vocabulary categories with an instance that is visible and within ``max_distance`` metres:
    the live counterpart of ``visible_object_map_1.5.json``."""
    cats = set(vocabulary.categories)
    out = set()
    for o in objects:
        if o.get("visible") and float(o.get("distance", 0.0)) <= max_distance and o.get("objectType") in cats:
            out.add(o["objectType"])
    return frozenset(out)


def detections_to_rows(detections: Sequence[dict], vocabulary: Vocabulary) -> np.ndarray:
    """Detector output -> rows of the offline detection format, (k, 264) float32."""
    rows = np.zeros((len(detections), DETECTION_COLUMNS), np.float32)  # (k, 264)
    for i, d in enumerate(detections):
        label = d["label"]
        idx = vocabulary.index(label) + 1 if isinstance(label, str) else int(label)
        if not 1 <= idx <= len(vocabulary):
            raise ValueError(f"detection {i}: label {label!r} outside 1..{len(vocabulary)}")
        feature = np.asarray(d.get("feature", np.zeros(DET_FEATURE_DIM)), np.float32).reshape(-1)
        if feature.shape != (DET_FEATURE_DIM,):
            raise ValueError(f"detection {i}: feature must have {DET_FEATURE_DIM} values, got {feature.shape}")
        box = np.asarray(d["box"], np.float32).reshape(-1)
        if box.shape != (4,):
            raise ValueError(f"detection {i}: box must be (x1, y1, x2, y2), got shape {box.shape}")
        rows[i, :DET_FEATURE_DIM] = feature
        rows[i, 256], rows[i, 257], rows[i, 260:264] = float(d["score"]), idx, box
    return rows


def thor_action(action: int, grid_size: float = 0.25, rotate_step: int = 45) -> dict | None:
    """Our action index -> an AI2-THOR ``controller.step`` dict; None for Done (no simulator call)."""
    name = ACTIONS[int(action)]
    if name == "MoveAhead":
        return {"action": "MoveAhead", "moveMagnitude": grid_size}
    if name in ("RotateLeft", "RotateRight"):
        return {"action": name, "degrees": rotate_step}
    if name in ("LookUp", "LookDown"):
        return {"action": name, "degrees": 30}
    return None


# ----------------------------------------------------------------------------------------------
# the env


class ThorObjectNavEnv(gym.Env):
    """ObjectNav in a live AI2-THOR controller, with the offline env's spaces, rewards and success.

    Args:
        controller: a running ``ai2thor`` Controller (or any object with ``step(dict) -> event``,
            ``reset(scene)`` and ``last_event``); see :func:`make_controller`.
        resnet_fn, detector_fn: the perception callables (see the module docstring).
        scenes: scene names ``reset`` draws from when no scene is given in ``options``.
        vocabulary: vocabulary name or path.
        max_steps: step limit (evaluation default 100).
        horizons: camera horizons allowed; LookUp/LookDown out of them fail like offline.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        controller: Any,
        resnet_fn: Callable[[np.ndarray], np.ndarray],
        detector_fn: Callable[[np.ndarray], Sequence[dict]],
        scenes: Sequence[str] = (),
        vocabulary: str | Vocabulary = "ai2thor",
        max_steps: int = 100,
        grid_size: float = 0.25,
        rotate_step: int = 45,
        horizons: tuple[int, ...] = (0, 30),
        visibility_distance: float = 1.5,
        step_penalty: float = -0.01,
        success_reward: float = 5.0,
        move_ahead_reward: float = 0.01,
        render_mode: str | None = None,
    ):
        self.controller = controller
        self.resnet_fn, self.detector_fn = resnet_fn, detector_fn
        self.scenes = list(scenes)
        self.vocabulary = load_vocabulary(vocabulary) if isinstance(vocabulary, str) else vocabulary
        self.max_steps, self.grid_size, self.rotate_step = int(max_steps), float(grid_size), int(rotate_step)
        self.horizons, self.visibility_distance = tuple(horizons), float(visibility_distance)
        self.step_penalty, self.success_reward, self.move_ahead_reward = step_penalty, success_reward, move_ahead_reward
        self.render_mode = render_mode
        self.observation_space = observation_space(len(self.vocabulary))
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._event = None

    def observe(self, event) -> dict[str, np.ndarray]:
        """The observation dict of an AI2-THOR event for the current target."""
        frame = np.asarray(event.frame)
        v = np.asarray(self.resnet_fn(frame), np.float32).reshape(-1)
        if v.size != int(np.prod(RESNET_SHAPE)):
            raise ValueError(f"resnet_fn must return {RESNET_SHAPE} values, got {v.size}")
        rows = detections_to_rows(self.detector_fn(frame), self.vocabulary)
        feats, boxes, scores = best_per_category(rows, len(self.vocabulary), image_size=float(max(frame.shape[:2])))
        return {"resnet": v.reshape(RESNET_SHAPE), "det_features": feats, "det_boxes": boxes, "det_scores": scores,
                "target": np.int64(self._target_index)}

    def _visible(self, event) -> bool:
        return self._target in visible_categories(event.metadata["objects"], self.vocabulary, self.visibility_distance)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """``options``: ``scene`` (else drawn from ``scenes``), ``target`` (else drawn among the
        scene's vocabulary objects), ``start`` state key (else the simulator's default pose)."""
        super().reset(seed=seed)
        options = dict(options or {})
        if "episode" in options:
            options.update(options.pop("episode"))
        scene = options.get("scene")
        if scene is None:
            if not self.scenes:
                raise ValueError("ThorObjectNavEnv.reset: pass options['scene'] or construct with scenes=[...]")
            scene = self.scenes[int(self.np_random.integers(len(self.scenes)))]
        event = self.controller.reset(scene)
        target = options.get("target")
        if target is None:
            present = sorted({o["objectType"] for o in event.metadata["objects"]} & set(self.vocabulary.categories))
            if not present:
                raise ValueError(f"scene {scene!r} has no object of vocabulary {self.vocabulary.name!r}")
            target = present[int(self.np_random.integers(len(present)))]
        self._target, self._target_index = target, self.vocabulary.index(target)
        if options.get("start"):
            x, z, rotation, horizon = (float(v) for v in options["start"].split("|"))
            y = event.metadata["agent"]["position"]["y"]
            event = self.controller.step({"action": "Teleport", "position": {"x": x, "y": y, "z": z},
                                          "rotation": {"x": 0, "y": rotation, "z": 0}, "horizon": horizon})
        self._event, self._scene, self._steps, self._success = event, scene, 0, False
        self._episode_id = str(options.get("id", f"{scene}|{target}"))
        self._shortest = options.get("shortest_path_length")
        return self.observe(event), self._info()

    def step(self, action):
        a = int(action)
        if not 0 <= a < len(ACTIONS):
            raise ValueError(f"action must be 0..{len(ACTIONS) - 1} ({ACTIONS}), got {action!r}")
        self._steps += 1
        if a == DONE:
            self._success = self._visible(self._event)
            reward = self.success_reward if self._success else self.step_penalty
            return self.observe(self._event), reward, True, False, self._info()
        horizon = int(round(self._event.metadata["agent"]["cameraHorizon"]))
        blocked = (ACTIONS[a] == "LookUp" and horizon - 30 not in self.horizons) or (
            ACTIONS[a] == "LookDown" and horizon + 30 not in self.horizons)
        moved = False
        if not blocked:
            self._event = self.controller.step(thor_action(a, self.grid_size, self.rotate_step))
            moved = bool(self._event.metadata.get("lastActionSuccess", True))
        reward = self.step_penalty + (self.move_ahead_reward if ACTIONS[a] == "MoveAhead" and moved else 0.0)
        truncated = self._steps >= self.max_steps
        return self.observe(self._event), reward, False, truncated, self._info()

    def _info(self) -> dict:
        return {"episode_id": self._episode_id, "scene": self._scene, "target_name": self._target,
                "room_type": room_type_from_name(self._scene) or "unknown",
                "state": state_key_from_agent(self._event.metadata["agent"], self.rotate_step),
                "path_length": self._steps, "success": self._success,
                "shortest_path_length": self._shortest if self._shortest is not None else -1}

    def render(self):
        return None if self._event is None else np.asarray(self._event.frame)
