"""`gmn test` and periodic validation: fixed episode lists, repeated runs, the baseline rows.

Results land in ``<run_dir>/test_results.json`` (``val_results.json`` with ``evaluation.split:
val``): SR/SPL per bucket, room type and target, mean ± std over the runs, and how the failed
episodes ended, for the trained policy ("ours"; plus "ours_greedy", argmax actions, when the
evaluation samples) and for the baselines of ``gmn.eval.baselines`` ("random", "rule", "oracle")
on the same episodes.
"""

from __future__ import annotations

import json
import os
from collections import defaultdict
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch

from gmn.envs.config import EnvConfig, eval_env_kwargs
from gmn.eval.baselines import BASELINES, OracleAgent
from gmn.eval.config import EvalConfig
from gmn.eval.metrics import mean_std, summarize
from gmn.eval.runner import run_episodes
from gmn.io import atomic_write_text


def fixed_episodes(data_dir: str, split: str, episodes_per_room_type: int, seed: int, vocabulary: str) -> list[dict]:
    """The fixed evaluation episodes of a split, generated once (seeded) and cached beside the data."""
    from gmn.envs.episodes import load_episodes, make_episodes

    name = f"episodes_{split}_{episodes_per_room_type}per_room_seed{seed}.json"
    path = Path(data_dir) / name
    if not os.access(data_dir, os.W_OK):
        path = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "gmn" / Path(data_dir).name / name
    if path.exists():
        episodes = load_episodes(str(path))
        from gmn.data.scenes import list_scenes

        scenes = set(list_scenes(data_dir, split))
        stale = sorted({e["scene"] for e in episodes} - scenes)
        if not stale:
            return episodes
        # The cache is derived data: a split that changed (e.g. regenerated with more scenes per
        # type) makes it stale, so it is sampled again rather than replayed on the wrong scenes.
        print(f"gmn: {path} lists scenes no longer in split {split!r} ({', '.join(stale[:4])}); sampling it again")
    make_episodes(data_dir=data_dir, split=split, episodes_per_room_type=episodes_per_room_type, seed=seed,
                  out=str(path), vocabulary=vocabulary)
    return load_episodes(str(path))


def interleave(episodes: list[dict], total: int | None) -> list[dict]:
    """Take ``total`` episodes round-robin over room types, so a short list still covers them all."""
    if total is None or total >= len(episodes):
        return episodes
    groups: dict[str, list[dict]] = defaultdict(list)
    for e in episodes:
        groups[e.get("room_type", "")].append(e)
    out, i = [], 0
    while len(out) < total:
        for g in groups.values():
            if i < len(g) and len(out) < total:
                out.append(g[i])
        i += 1
    return out


def evaluate_split(agent, env_kwargs: dict, data_dir: str, split: str, episodes_per_room_type: int,
                   greedy: bool, num_envs: int, seed: int, device, total_episodes: int | None = None,
                   vocabulary: str = "ai2thor", run_seed: int = 0, sample_done_offset: float = 0.0,
                   sample_temperature: float = 1.0) -> dict:
    """Play the fixed episodes of ``split`` with ``agent`` (a policy, a baseline, None = random);
    ``sample_done_offset``: added to a sampled policy's Done logit (``EvalConfig.sample_done_offset``);
    ``sample_temperature``: a sampled policy draws from softmax(logits / it) (``EvalConfig.sample_temperature``)."""
    episodes = interleave(fixed_episodes(data_dir, split, episodes_per_room_type, seed, vocabulary), total_episodes)
    def make_env():
        return gym.make("gmn/ObjectNav-v0", disable_env_checker=True, **env_kwargs)

    policy = agent if isinstance(agent, torch.nn.Module) else None
    was_training = policy.training if policy is not None else False
    if policy is not None:
        policy.eval()
    try:
        results = run_episodes(make_env, episodes, agent, greedy=greedy, num_envs=num_envs, seed=run_seed, device=device,
                               sample_done_offset=sample_done_offset, sample_temperature=sample_temperature)
    finally:
        if policy is not None and was_training:
            policy.train()
    out = summarize(results)
    out["episodes"] = results
    return out


def _aggregate(run_summaries: list[dict]) -> dict:
    """mean ± std over runs for every (group, key, bucket, metric)."""
    def agg(getter):
        m, s = mean_std([getter(r) for r in run_summaries])
        return {"mean": m, "std": s}

    out: dict[str, Any] = {"overall": {}}
    buckets = run_summaries[0]["overall"].keys()
    for b in buckets:
        out["overall"][b] = {"SR": agg(lambda r: r["overall"][b]["SR"]), "SPL": agg(lambda r: r["overall"][b]["SPL"]),
                             "n": run_summaries[0]["overall"][b]["n"]}
    out["failures"] = {k: agg(lambda r: r["failures"][k]) for k in run_summaries[0].get("failures", {})}
    for group in ("room_type", "target"):
        out[group] = {}
        for key in run_summaries[0][group]:
            out[group][key] = {b: {"SR": agg(lambda r: r[group][key][b]["SR"]), "SPL": agg(lambda r: r[group][key][b]["SPL"]),
                                   "n": run_summaries[0][group][key][b]["n"]} for b in buckets}
    return out


def failure_counts(episodes: list[dict]) -> dict[str, int]:
    """How the failed episodes of one run ended: ``wrong_done`` (Done away from the target) or
    ``step_limit`` (the episode ran out of steps)."""
    failed = [e for e in episodes if not e["success"]]
    limit = sum(1 for e in failed if e["steps"] >= e["max_steps"])
    return {"wrong_done": len(failed) - limit, "step_limit": limit}


def evaluation_rows(policy, greedy: bool) -> list[tuple[str, Any, bool]]:
    """(row name, agent, greedy) of every row of a test: the policy as configured (``evaluation.greedy``),
    the policy greedy as well when that samples, then the baselines."""
    rows = [("ours", policy, greedy)]
    if not greedy:
        rows.append(("ours_greedy", policy, True))
    return rows + [(name, cls(), False) for name, cls in BASELINES.items()]


def run_test(policy, env: EnvConfig, evaluation: EvalConfig, run_dir: Path, checkpoint: str | None = None,
             device="cpu", logger=None) -> dict:
    """Evaluate ``policy`` and the baselines on the fixed episodes of ``evaluation.split`` (test unless
    set to val) of ``env.data_dir``; write ``<run_dir>/<split>_results.json`` (+ .csv, .md).
    ``logger``: a WandbLogger also gets the numbers (test split only)."""
    ev, config = evaluation, policy.config
    kwargs = eval_env_kwargs(env, ev.split, config.vocabulary)
    per_method = {}
    for name, agent, greedy in evaluation_rows(policy, ev.greedy):
        deterministic = greedy or isinstance(agent, OracleAgent)
        runs = []
        for r in range(ev.runs):
            s = evaluate_split(agent, kwargs, env.data_dir, ev.split, ev.test_episodes_per_room_type, greedy,
                               ev.num_envs, ev.episode_seed, device, vocabulary=config.vocabulary, run_seed=r,
                               sample_done_offset=ev.sample_done_offset, sample_temperature=ev.sample_temperature)
            s["failures"] = failure_counts(s.pop("episodes"))
            runs.append(s)
            if deterministic:
                runs.extend([s] * (ev.runs - 1))  # greedy / oracle runs are identical: do not re-run them
                break
        per_method[name] = {**_aggregate(runs), "runs": runs}
    results = {
        "checkpoint": checkpoint,
        "data_dir": env.data_dir,
        "split": ev.split,
        "runs": ev.runs,
        "greedy": ev.greedy,
        "sample_done_offset": ev.sample_done_offset,
        "sample_temperature": ev.sample_temperature,
        "episodes": per_method["ours"]["overall"]["ALL"]["n"],
        "model_config": asdict(config),
        **per_method,  # "ours", ["ours_greedy"], "random", "rule", "oracle"
    }
    atomic_write_text(run_dir / f"{ev.split}_results.json", json.dumps(results, indent=2, default=float))
    from gmn.eval.run_results import write_run_tables

    write_run_tables(results, run_dir)  # <split>_results.csv and .md (paper Tables II-III shape) beside the JSON
    if ev.split == "test":
        _log_wandb(logger, results)
    return results


def _log_wandb(logger, results: dict) -> None:
    """With an active WandbLogger: the per-bucket numbers as a W&B table and run summary."""
    if logger is None or type(logger).__name__ != "WandbLogger":
        return
    import wandb

    from gmn.eval.run_results import RUN_CSV_FIELDS, run_records

    recs = [r for r in run_records(results) if r["group"] == "overall"]
    logger.experiment.log({"test/results": wandb.Table(columns=RUN_CSV_FIELDS, data=[[r[k] for k in RUN_CSV_FIELDS] for r in recs])})
    for r in recs:
        for m in ("SR", "SPL"):
            if r[f"{m}_mean"] is not None:
                logger.experiment.summary[f"test/{r['method']}/{m}/{r['bucket']}"] = r[f"{m}_mean"]
