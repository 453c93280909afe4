"""The baseline agents every result is reported beside: random, an observation-only rule, the oracle.

A baseline is any object with two methods, played by ``gmn.eval.runner.run_episodes`` exactly like a
policy, on the same fixed episodes:

* ``reset(obs, info, seed)`` — a new episode starts; ``seed`` is the runner's per-episode seed, so
  an agent that draws random numbers makes its own generator from it (results then do not depend
  on how many env copies the runner uses);
* ``act(obs, info) -> int`` — the action (``gmn.observation.ACTIONS``) for this observation.

The runner plays each env copy with its own copy of the agent, so an agent's episode memory lives
in its attributes. ``info`` is the env's info dict: only the oracle reads it (``expert_action``);
the random and rule agents see the observation alone, as a learned policy does.

* ``RandomAgent`` — uniform over the 6 actions (paper Table II "Random").
* ``RuleAgent`` — turns until the target's detection appears, centres it, walks to it, calls Done
  when its box is large or it cannot get closer; otherwise a full turn, then wanders. Its
  constants were tuned on the val split (docs/evaluation.md).
* ``OracleAgent`` — follows the offline graph's shortest-path expert (``info["expert_action"]``):
  SR 100 and SPL 100 by construction, an upper bound and a check of the metric code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from gmn.observation import ACTIONS, DONE

MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, LOOK_UP, LOOK_DOWN = range(5)
FULL_CIRCLE = 8  # turns of 45°


class RandomAgent:
    """Uniform over the actions, from a per-episode ``torch.Generator`` seeded by the runner (the
    draws are those of the runner's former ``policy=None`` path, so earlier figures reproduce)."""

    def reset(self, obs: dict, info: dict, seed: int) -> None:
        self.generator = torch.Generator().manual_seed(seed)

    def act(self, obs: dict, info: dict) -> int:
        probs = torch.softmax(torch.zeros(len(ACTIONS)), -1)
        return int(torch.multinomial(probs, 1, generator=self.generator))


class OracleAgent:
    """The shortest-path expert of the offline graph: Done where the target is visible, else the
    move nearest the target. Reads ``info["expert_action"]`` (the env computes it; not an
    observation), so it exists only where the graph is known (offline data)."""

    def reset(self, obs: dict, info: dict, seed: int) -> None:
        pass

    def act(self, obs: dict, info: dict) -> int:
        return int(info["expert_action"])


@dataclass
class RuleAgent:
    """An observation-only rule: reads the target's detection (``det_boxes``/``det_scores`` at
    ``obs["target"]``), whether the last MoveAhead changed the view, and its own memory.

    Per step, in order:

    1. target detected: call Done when its box covers ``done_area`` of the image, or when a
       MoveAhead towards the centred target was blocked (it cannot get closer); turn towards it
       while its centre is more than ``centre_tol`` off the image centre; else walk ahead;
    2. otherwise the search: first a full circle in place (8 × 45°), then wander — walk ahead until
       blocked, then turn a random 1–3 steps left or right (the only randomness; per-episode
       ``numpy`` generator from the runner's seed) — and every ``rescan_every`` steps of wandering
       turn a full circle again.

    The camera stays level (horizon 0), where episodes start.
    """

    done_area: float = 0.03
    """Done when the target's box covers at least this fraction of the image."""
    centre_tol: float = 0.3
    """Turn towards the target while its box centre is further than this from the image centre (x).
    Not below ~0.21: a 45° turn moves an object by about half the width of a 90° view, so a tighter
    tolerance swings left and right around the target until the step limit (docs/evaluation.md)."""
    rescan_every: int = 12
    """While wandering, turn a full circle again after this many steps (0: never)."""

    def reset(self, obs: dict, info: dict, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.prev_view: np.ndarray | None = None  # resnet features of the last step
        self.prev_action: int | None = None
        self.turns_left = FULL_CIRCLE  # the initial full circle
        self.turn_dir = ROTATE_RIGHT
        self.wander_steps = 0

    def act(self, obs: dict, info: dict | None = None) -> int:
        view = np.asarray(obs["resnet"])
        blocked = self.prev_action == MOVE_AHEAD and self.prev_view is not None and np.array_equal(view, self.prev_view)
        self.prev_view = view
        action = self._decide(obs, blocked)
        self.prev_action = action
        return action

    def _decide(self, obs: dict, blocked: bool) -> int:
        k = int(obs["target"])
        if float(obs["det_scores"][k]) > 0:
            x1, y1, x2, y2 = (float(v) for v in obs["det_boxes"][k])
            cx, area = 0.5 * (x1 + x2), (x2 - x1) * (y2 - y1)
            if area >= self.done_area or blocked:
                return DONE
            if cx < 0.5 - self.centre_tol:
                return ROTATE_LEFT
            if cx > 0.5 + self.centre_tol:
                return ROTATE_RIGHT
            return MOVE_AHEAD
        if self.turns_left > 0:
            self.turns_left -= 1
            return self.turn_dir
        self.wander_steps += 1
        if self.rescan_every and self.wander_steps % self.rescan_every == 0:
            self.turns_left = FULL_CIRCLE - 1
            return self.turn_dir
        if blocked:
            self.turn_dir = ROTATE_LEFT if self.rng.random() < 0.5 else ROTATE_RIGHT
            self.turns_left = int(self.rng.integers(0, 3))  # this turn and 0-2 more
            return self.turn_dir
        return MOVE_AHEAD


BASELINES = {"random": RandomAgent, "rule": RuleAgent, "oracle": OracleAgent}
"""The baseline rows of every results file, by name."""
