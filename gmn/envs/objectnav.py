"""``gmn/ObjectNav-v0``: object-goal navigation over offline scenes (the field's protocol: docs/task.md).

::

    env = gymnasium.make("gmn/ObjectNav-v0", data_dir="data/quickstart", split="train")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(action)   # action in 0..5, 5 = Done

The agent starts at a random reachable state (horizon 0, any rotation) of a random scene of the
split; the target is a category of the scene's room type that is present and visible from
somewhere. An episode ends at Done (``terminated``) or at the step limit (``truncated``); it is a
success when Done is called while an instance of the target is visible (``visible_object_map_1.5``:
in view, not occluded, within 1.5 m). Rewards: −0.01 per step, +0.01 more for a MoveAhead that
moves, +5 on success (replacing the step reward), plus optional L-sTDE shaping.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gmn.data.vocabulary import load_vocabulary
from gmn.envs.episodes import candidate_starts, candidate_targets, load_episodes
from gmn.envs.offline import MOVE_AHEAD, OfflineScene, parse_state_key, shared_scene
from gmn.data.scenes import SPLITS, list_scenes
from gmn.observation import ACTIONS, DONE, observation_space

TRAIN_MAX_STEPS = 30  # the field's training limit
EVAL_MAX_STEPS = 100
EVAL_MAX_STEPS_LIVING_ROOM = 200  # living rooms are the largest AI2-THOR scenes


class ObjectNavEnv(gym.Env):
    """ObjectNav over the offline scenes of one split of ``data_dir``.

    Args:
        data_dir: offline data root (``gmn data synth`` output or ``AI2Thor_offline_data_2.0.2``).
        split: ``train`` | ``val`` | ``test`` (``splits.json``, else the FloorPlan rule).
        vocabulary: vocabulary name or JSON path; N = its size.
        scenes: explicit scene folder names (overrides the split's list).
        room_types: keep only scenes of these room types.
        max_steps: step limit; None = 30 for train, 100 for val/test (200 in living rooms).
        episodes: a fixed episode list (path to a ``gmn data episodes`` file, or the list itself);
            ``reset()`` then walks it in order (``reset(seed=...)`` rewinds it to the start).
        step_penalty, success_reward, move_ahead_reward: the protocol's rewards (docs/task.md, *Rewards*).
        shaping_coef: L-sTDE shaping, ``+coef × (d_before − d_after)`` in path nodes; 0 = off.
        collision_penalty: ``−penalty`` more for a move that leaves the state unchanged (a MoveAhead
            into a wall or furniture, a Look past its limit); 0 = off (the protocol's rewards).
        start_max_distance: curriculum cap, in actions to the nearest state where the target is
            visible (so L <= cap + 1 nodes); None = anywhere. Settable
            between episodes (``envs.set_attr("start_max_distance", k)``).
        render_mode: ``rgb_array`` (the frame from ``images.hdf5``, else a top-down map) or None.
        max_open_scenes: this env holds the HDF5 files of at most this many recent scenes open (memory,
            file handles; a scene shared with another env of the process stays open while either holds it).
        expert_labels: what ``info["expert_mask"]`` holds: ``shortest`` — the actions that start a
            shortest path (``OfflineScene.optimal_actions``); ``approach`` — also MoveAhead at a goal
            state when it reaches another goal state (``OfflineScene.approach_actions``).
            ``info["expert_action"]`` is the shortest-path expert's either way.
        obs_source: ``memory`` (default): each scene's observations are read once into a per-process
            table (``OfflineScene.preload``), a step is an array lookup; ``hdf5``: one HDF5 read per
            step (no preload; for scenes too large to hold in memory).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        data_dir: str,
        split: str = "train",
        vocabulary: str = "ai2thor",
        scenes: Sequence[str] | None = None,
        room_types: Sequence[str] | None = None,
        max_steps: int | None = None,
        episodes: str | Sequence[dict] | None = None,
        step_penalty: float = -0.01,
        success_reward: float = 5.0,
        move_ahead_reward: float = 0.01,
        shaping_coef: float = 0.0,
        collision_penalty: float = 0.0,
        start_max_distance: int | None = None,
        render_mode: str | None = None,
        max_open_scenes: int = 4,
        obs_source: str = "memory",
        expert_labels: str = "shortest",
    ):
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        if max_steps is not None and int(max_steps) < 1:
            raise ValueError(f"max_steps must be None or an integer >= 1, got {max_steps!r}")
        if obs_source not in ("memory", "hdf5"):
            raise ValueError(f"obs_source must be 'memory' or 'hdf5', got {obs_source!r}")
        self.obs_source = obs_source
        if expert_labels not in ("shortest", "approach"):
            raise ValueError(f"expert_labels must be 'shortest' or 'approach', got {expert_labels!r}")
        self.expert_labels = expert_labels
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.data_dir = Path(data_dir)
        self.split = split
        self.vocabulary = load_vocabulary(vocabulary)
        names = list(scenes) if scenes is not None else list_scenes(self.data_dir, split)
        self.scenes: dict[str, OfflineScene] = {}
        for name in names:
            scene = shared_scene(self.data_dir / name, self.vocabulary)  # parsed once per process
            if room_types is None or scene.room_type in room_types:
                self.scenes[name] = scene
        if not self.scenes:
            raise ValueError(
                f"no scenes for split={split!r}, room_types={room_types!r} under {str(self.data_dir)!r} "
                f"(scenes listed: {names[:8]})"
            )
        self.scene_names = sorted(self.scenes)
        self.max_steps = None if max_steps is None else int(max_steps)
        self.step_penalty = float(step_penalty)
        self.success_reward = float(success_reward)
        self.move_ahead_reward = float(move_ahead_reward)
        self.shaping_coef = float(shaping_coef)
        if not float(collision_penalty) >= 0.0:
            raise ValueError(f"collision_penalty must be a number >= 0, got {collision_penalty!r}")
        self.collision_penalty = float(collision_penalty)
        self.start_max_distance = start_max_distance
        self.render_mode = render_mode
        self.max_open_scenes = max(1, int(max_open_scenes))
        self._open: OrderedDict[str, None] = OrderedDict()
        if isinstance(episodes, (str, Path)):
            episodes = load_episodes(str(episodes))
        self.episodes = None if episodes is None else list(episodes)
        self._cursor = 0

        self.observation_space = observation_space(len(self.vocabulary))
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._scene: OfflineScene | None = None

    # -- episode set-up ------------------------------------------------------------------------

    def _activate(self, name: str) -> OfflineScene:
        if name not in self.scenes:
            raise ValueError(f"scene {name!r} is not among this env's scenes ({self.scene_names[:8]}...)")
        # Keep the HDF5 files of the few most recent scenes open; close the least recently used.
        if name in self._open:
            self._open.move_to_end(name)
        else:
            self._open[name] = None
            self.scenes[name].acquire()
        while len(self._open) > self.max_open_scenes:
            old, _ = self._open.popitem(last=False)
            self.scenes[old].release()  # closes its files unless another env of this process holds it
        return self.scenes[name]

    def _sample_episode(self) -> dict:
        rng = self.np_random
        order = rng.permutation(len(self.scene_names))
        for i in order:  # a scene without any usable target is skipped
            scene = self.scenes[self.scene_names[int(i)]]
            targets = candidate_targets(scene)
            if not targets:
                continue
            target = targets[int(rng.integers(len(targets)))]
            starts = candidate_starts(scene, target, self.start_max_distance)
            if starts.size == 0:
                continue
            start = scene.states[int(starts[int(rng.integers(starts.size))])]
            return {"scene": scene.name, "target": target, "start": start}
        raise ValueError(f"no scene of split {self.split!r} under {str(self.data_dir)!r} has a reachable target")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode. ``options`` may hold ``episode`` (a dict with ``scene``, ``target``,
        ``start`` and optionally ``id``), or any of ``scene`` / ``target`` / ``start`` to fix them."""
        super().reset(seed=seed)
        options = dict(options or {})
        if "episode" in options:
            episode = dict(options["episode"])
        elif self.episodes is not None:
            if seed is not None:
                self._cursor = 0  # a seed makes reset reproducible: the fixed list starts over
            episode = dict(self.episodes[self._cursor % len(self.episodes)])
            self._cursor += 1
        elif {"scene", "target", "start"} & set(options):
            episode = self._fixed_from_options(options)
        else:
            episode = self._sample_episode()
        return self._begin(episode)

    def _fixed_from_options(self, options: dict) -> dict:
        rng = self.np_random
        name = options.get("scene", self.scene_names[int(rng.integers(len(self.scene_names)))])
        if name not in self.scenes:
            raise ValueError(f"options['scene']={name!r} is not among this env's scenes ({self.scene_names[:8]})")
        scene = self.scenes[name]
        targets = candidate_targets(scene)
        target = options.get("target") or (targets[int(rng.integers(len(targets)))] if targets else None)
        if target is None:
            raise ValueError(f"scene {name!r} has no reachable target; pass options['target']")
        start = options.get("start")
        if start is None:
            starts = candidate_starts(scene, target, self.start_max_distance)
            if starts.size == 0:
                raise ValueError(f"scene {name!r}: target {target!r} is reachable from no start state")
            start = scene.states[int(starts[int(rng.integers(starts.size))])]
        return {"scene": name, "target": target, "start": start}

    def _begin(self, episode: dict) -> tuple[dict, dict]:
        for k in ("scene", "target", "start"):
            if k not in episode:
                raise ValueError(f"episode {episode!r}: missing key {k!r} (expected scene, target, start)")
        scene = self._activate(episode["scene"])
        target = episode["target"]
        self._target_index = self.vocabulary.index(target)
        self._state = scene.state_index(episode["start"])
        self._distance = scene.distances(target)
        self._expert = scene.expert_actions(target)
        self._optimal = scene.approach_actions(target) if self.expert_labels == "approach" else scene.optimal_actions(target)
        d0 = int(self._distance[self._state])
        if d0 < 0:
            raise ValueError(f"episode {episode!r}: target {target!r} is unreachable from start {episode['start']!r}")
        self._scene = scene
        self._target = target
        self._start = scene.states[self._state]
        self._steps = 0
        self._done = False
        self._success = False
        self._last_action_success = True
        self._shortest = d0 + 1  # nodes
        self._episode_id = str(episode.get("id", f"{scene.name}|{target}|{self._start}"))
        self._limit = self._step_limit(scene)
        return self._observation(), self._info()

    def _step_limit(self, scene: OfflineScene) -> int:
        if self.max_steps is not None:
            return self.max_steps
        if self.split == "train":
            return TRAIN_MAX_STEPS
        return EVAL_MAX_STEPS_LIVING_ROOM if scene.room_type == "living_room" else EVAL_MAX_STEPS

    # -- stepping ------------------------------------------------------------------------------

    def step(self, action):
        if self._scene is None or self._done:
            raise RuntimeError("ObjectNavEnv.step() called before reset() or after the episode ended")
        try:
            a = int(action)
        except (TypeError, ValueError):
            raise ValueError(f"action must be an integer 0..{len(ACTIONS) - 1} ({ACTIONS}), got {action!r}") from None
        if not 0 <= a < len(ACTIONS) or a != np.asarray(action).item():
            raise ValueError(f"action must be an integer 0..{len(ACTIONS) - 1} ({ACTIONS}), got {action!r}")
        self._steps += 1
        terminated = False
        if a == DONE:
            self._success = self._target in self._scene.visible_categories(self._scene.states[self._state])
            reward = self.success_reward if self._success else self.step_penalty
            terminated = True
            self._last_action_success = True
        else:
            before = self._state
            self._state = int(self._scene.transition_table[before, a])
            self._last_action_success = self._state != before
            reward = self.step_penalty
            # Only a MoveAhead that moves earns the exploration bonus (decision: bumping a wall
            # would otherwise be free, and agents learn to do it).
            if a == MOVE_AHEAD and self._last_action_success:
                reward += self.move_ahead_reward
            if not self._last_action_success:
                reward -= self.collision_penalty
            if self.shaping_coef:
                reward += self.shaping_coef * float(self._distance[before] - self._distance[self._state])
        truncated = not terminated and self._steps >= self._limit
        self._done = terminated or truncated
        return self._observation(), float(reward), terminated, truncated, self._info()

    def _observation(self) -> dict[str, np.ndarray]:
        if self.obs_source == "hdf5":
            key = self._scene.states[self._state]
            resnet = self._scene.resnet(key)
            feats, boxes, scores = self._scene.detections(key)
        else:
            # Fresh copies of the in-memory table's rows (gymnasium: callers keep what they are given).
            resnet, feats, boxes, scores = self._scene.observation_at(self._state)
        return {
            "resnet": resnet.copy(),  # (512, 7, 7)
            "det_features": feats.copy(),  # (N, 256)
            "det_boxes": boxes.copy(),  # (N, 4)
            "det_scores": scores.copy(),  # (N,)
            "target": np.int64(self._target_index),  # (), int64 scalar (gymnasium Discrete)
        }

    def _info(self) -> dict[str, Any]:
        d = int(self._distance[self._state])
        return {
            "episode_id": self._episode_id,
            "scene": self._scene.name,
            "room_type": self._scene.room_type or "unknown",
            "target_name": self._target,
            "target": self._target_index,
            "start_state": self._start,
            "state": self._scene.states[self._state],
            "shortest_path_length": self._shortest,  # L at the episode start, nodes
            "distance": d + 1 if d >= 0 else -1,  # L from the current state, nodes
            # P: actions taken, the final Done included (SAVN compute_spl): an optimal episode, d moves
            # then Done, has P = d + 1 = L.
            "path_length": self._steps,
            "steps": self._steps,
            "max_steps": self._limit,
            "success": self._success,
            "last_action_success": self._last_action_success,
            # The shortest-path expert's action here (imitation labels, the oracle agent); not an observation.
            "expert_action": int(self._expert[self._state]),
            "expert_mask": int(self._optimal[self._state]),  # bit a: action a is on a shortest path
        }

    # -- rendering -----------------------------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array" or self._scene is None:
            return None
        state = self._scene.states[self._state]
        if self._scene.has_images:
            return self._scene.image(state)
        return self._top_down()

    def _top_down(self, cell_px: int = 12) -> np.ndarray:
        """A map of the scene: free cells grey, cells where the target is visible green, agent red."""
        scene = self._scene
        xz = np.array([parse_state_key(s)[:2] for s in scene.states])  # (S, 2)
        ij = np.round((xz - xz.min(0)) / 0.25).astype(int)
        h, w = ij[:, 1].max() + 1, ij[:, 0].max() + 1
        img = np.zeros((h, w, 3), np.uint8)
        img[ij[:, 1], ij[:, 0]] = (110, 110, 110)
        goals = scene.goal_states(self._target)
        img[ij[goals, 1], ij[goals, 0]] = (40, 170, 60)
        img[ij[self._state, 1], ij[self._state, 0]] = (220, 40, 40)
        # Flip so +z points up, then upscale to visible pixels.
        return np.ascontiguousarray(np.repeat(np.repeat(img[::-1], cell_px, 0), cell_px, 1))

    def close(self):
        for name, scene in self.scenes.items():
            scene.release(held=name in self._open)  # files stay open for the other envs that hold the scene
        self._open.clear()

