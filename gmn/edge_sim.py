"""``gmn edge-sim``: sim-in-the-loop — the edge runtime's own control loop and ONNX policy against
the offline benchmark (docs/edge_runtime.md, *Sim-in-the-loop*).

::

    gmn edge-sim --model exported/x --data_dir data/synth [--split test] [--episodes_per_room_type 10]

Each fixed evaluation episode (the list ``gmn test`` uses) runs through
``gmn_edge.loop.run_episode`` — the function ``gmn-edge run`` drives a robot with — with the
environment in the two places the robot's hardware would be: the *source* hands the env's
observation features where perception would produce them from a frame, and the *sink* turns each
command's ``action_index`` into ``env.step``. Only the perception models are left out; everything
after them (sidecar, state handling, the loop, greedy choice, motion primitives) is the robot's
code path. SR/SPL are reported with ``gmn.eval.metrics.summarize``, like ``gmn test``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import numpy as np

from gmn.observation import PERCEPTION_KEYS


class SimSource:
    """The environment as the loop's frame source: a 'frame' is the env's observation dict."""

    def __init__(self, obs: dict) -> None:
        self.obs = obs

    def read(self, timeout: float, newer_than: Optional[float] = None) -> dict:
        return self.obs

    def perceive(self, frame: dict) -> dict[str, np.ndarray]:
        return {k: np.asarray(frame[k], np.float32)[None] for k in PERCEPTION_KEYS}  # (1, ...) each


class SimSink:
    """The environment as the loop's actuator: a command's action steps the env."""

    def __init__(self, env, source: SimSource) -> None:
        self.env, self.source = env, source
        self.info: Optional[dict] = None
        self.stops: list[str] = []

    def send(self, cmd: dict) -> None:
        if cmd.get("action_index") is None:
            self.stops.append(cmd.get("reason", ""))
            return
        obs, _, terminated, truncated, info = self.env.step(int(cmd["action_index"]))
        self.source.obs, self.info = obs, info

    def stop(self, reason: str, step: Optional[int] = None) -> bool:
        self.stops.append(reason)
        return True

    def close(self) -> None:
        pass


def edge_sim(model: str, data_dir: str, split: str = "test", episodes_per_room_type: int = 10,
             max_episodes: Optional[int] = None, episode_seed: int = 0, room_types: Optional[list[str]] = None,
             max_steps: Optional[int] = None, threads: int = 1, step_budget_ms: float = 1000.0,
             sample: bool = False, seed: int = 0, sample_done_offset: Optional[float] = None,
             sample_temperature: Optional[float] = None,
             out: Optional[str] = None) -> dict:
    """Run the exported policy through the edge runtime's loop on the benchmark; print SR/SPL.

    Args:
        model: a ``gmn export`` folder.
        data_dir: offline data root (``gmn data synth`` output or AI2-THOR offline data).
        split: train | val | test.
        episodes_per_room_type: size of the fixed episode list per room type (as ``gmn test``).
        max_episodes: run only the first this many episodes (round-robin over room types).
        episode_seed: seed of the fixed episode list.
        room_types: keep only these room types.
        max_steps: step limit override (default: the env's, 100 / 200 in living rooms).
        threads: onnxruntime intra-op threads.
        step_budget_ms: the loop's per-step budget (policy only here: no perception).
        sample: draw actions from softmax(logits) (``gmn-edge run --sample``) instead of argmax.
        seed: seed of the sampling; episode i uses ``(seed, i)``.
        sample_done_offset: with ``sample``, added to the Done logit before each draw
            (``gmn-edge run --sample-done-offset``; ``evaluation.sample_done_offset`` of ``gmn test``);
            default: the model folder's ``sampling.done_offset`` (the checkpoint's config), else 0.
        sample_temperature: with ``sample``, each draw is from softmax(logits / it)
            (``gmn-edge run --sample-temperature``; ``evaluation.sample_temperature`` of ``gmn test``);
            default: the model folder's ``sampling.temperature``, else 1.
        out: write the results JSON here.
    Returns:
        ``summarize(episodes)`` plus ``episodes`` (final info of each, with its ``actions``).
    """
    import gymnasium as gym

    import gmn  # noqa: F401 - registers gmn/ObjectNav-v0
    from gmn.envs.config import EnvConfig, eval_env_kwargs
    from gmn.eval.evaluate import fixed_episodes, interleave
    from gmn.eval.metrics import summarize
    from gmn.eval.run_results import sampling_note
    from gmn.io import atomic_write_text
    from gmn_edge.loop import LoopConfig, run_episode
    from gmn_edge.model import EdgeModel
    from gmn_edge.motion import MotionConfig, MotionState
    from gmn_edge.sidecar import check_sampling

    if sample_done_offset and not sample:
        raise ValueError(f"sample_done_offset={sample_done_offset!r} needs sample=True (greedy actions ignore it)")
    check_sampling(sample_temperature, sample_done_offset, ("sample_temperature", "sample_done_offset"))
    if sample_temperature not in (None, 1.0) and not sample:
        raise ValueError(f"sample_temperature={sample_temperature!r} needs sample=True (greedy actions ignore it)")
    edge = EdgeModel(model, threads=threads, perception=False)
    if sample:  # the model folder's sampling (what the checkpoint's `gmn test` plays) unless given
        sample_temperature = edge.sampling[0] if sample_temperature is None else float(sample_temperature)
        sample_done_offset = edge.sampling[1] if sample_done_offset is None else float(sample_done_offset)
    else:  # greedy ignores both
        sample_temperature, sample_done_offset = 1.0, 0.0
    vocabulary = edge.sidecar["model_config"]["vocabulary"]
    episodes = fixed_episodes(data_dir, split, episodes_per_room_type, episode_seed, vocabulary)
    if room_types is not None:
        episodes = [e for e in episodes if e.get("room_type") in room_types]
    episodes = interleave(episodes, max_episodes)
    if not episodes:
        raise ValueError(f"no episodes for split={split!r}, room_types={room_types!r} under {data_dir!r}")
    # room_types filters the episode list above; the env keeps every scene of the split.
    env_cfg = EnvConfig(data_dir=data_dir, eval_max_steps=None if max_steps is None else int(max_steps))
    kwargs = eval_env_kwargs(env_cfg, split, vocabulary)
    env = gym.make("gmn/ObjectNav-v0", disable_env_checker=True, **kwargs)
    results = []
    try:
        for i, episode in enumerate(episodes):
            obs, info = env.reset(seed=episode_seed + i, options={"episode": episode})
            source = SimSource(obs)
            sink = SimSink(env, source)
            config = LoopConfig(max_steps=int(info["max_steps"]), step_budget_s=step_budget_ms / 1e3)
            res = run_episode(edge.policy, source, sink, int(info["target"]), edge.actions, edge.done_action,
                              MotionState(MotionConfig()), config,
                              rng=np.random.default_rng([seed, i]) if sample else None,
                              done_offset=sample_done_offset, temperature=sample_temperature)
            final = dict(sink.info if sink.info is not None else info)
            final.update(episode_index=i, actions=res.actions, outcome=res.outcome,
                         mean_policy_ms=1e3 * float(np.mean(res.compute_s)) if res.compute_s else None)
            results.append(final)
    finally:
        env.close()
    summary = summarize(results)
    summary["episodes"] = results
    all_ = summary["overall"]["ALL"]
    l5 = summary["overall"]["L>=5"]
    fmt = lambda v: "–" if v is None else f"{v:.1f}"  # noqa: E731
    print(f"gmn edge-sim: {len(results)} episodes of {split}, {'sampled' if sample else 'greedy'} actions{sampling_note(sample_done_offset, sample_temperature)} — SR {fmt(all_['SR'])} % SPL {fmt(all_['SPL'])} % "
          f"(L>=5: n={l5['n']}, SR {fmt(l5['SR'])} % SPL {fmt(l5['SPL'])} %); "
          f"mean policy step {np.mean([r['mean_policy_ms'] for r in results if r['mean_policy_ms']]):.2f} ms")
    if out is not None:
        atomic_write_text(out, json.dumps({"model": str(Path(model)), "data_dir": data_dir, "split": split,
                                           "sample": sample, "seed": seed,
                                           "sample_done_offset": sample_done_offset,
                                           "sample_temperature": sample_temperature, **summary},
                                          indent=2, default=float))
    return summary
