"""In-process A/B of the rollout's two copy levers (2026-12-25): ``PolicyState.reset`` returning the
state itself when no env starts an episode (before: every field multiplied by 1 at every step) and
``TemporalScan``'s one-layer state as a view (before: ``torch.stack`` of one tensor, a copy).

    python docs/results/rollout_levers/ab.py [--threads 2] [--iters 12] [--check 4]

Both are meant to be bitwise the same computation: ``--check K`` first runs K DAgger iterations of
the quickstart on two runners built alike, one per variant, and compares with ``torch.equal``
every rollout field (observations, actions, log-probs, values, rewards, dones, expert labels), the
recurrent state after each rollout and every parameter after each update; it stops with an error
on the first difference. Then the quickstart's DAgger step (configs/quickstart.yaml's envs,
rollout steps and replays; ``scripts/bench_train.py``'s runner) alternates between the variants for
``--iters`` recorded iterations; ``bench_train.print_ab_table`` gives the medians of the step, the
update and the rollout alone, with the load average (docs/training.md, *Throughput*).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch
import yaml

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "scripts"))

from bench_train import _Runner, print_ab_table  # noqa: E402

from gmn.models import temporal  # noqa: E402
from gmn.models.config import ModelConfig  # noqa: E402
from gmn.models.state import PolicyState, reset_rows  # noqa: E402

_RESET, _STACK = PolicyState.reset, temporal._stack_layers


def _reset_before(self, done):
    keep = 1.0 - done.to(self.lstm_h.dtype)
    return PolicyState(*(reset_rows(t, keep) for t in self))


VARIANTS = {"before": (_reset_before, lambda states: torch.stack(states, 1)), "after": (_RESET, _STACK)}


def use(name: str) -> None:
    PolicyState.reset, temporal._stack_layers = VARIANTS[name]


def _tensors(runner: _Runner) -> dict[str, torch.Tensor]:
    """Every rollout field, the collector's state and the parameters of one runner, by name."""
    st, out = runner.col.storage, {}
    for key, value in vars(st).items():
        if isinstance(value, torch.Tensor):
            out[f"storage.{key}"] = value
        elif isinstance(value, dict):
            out.update({f"storage.{key}.{k}": v for k, v in value.items() if isinstance(v, torch.Tensor)})
    out.update({f"state.{k}": v for k, v in runner.col.state._asdict().items()})
    out.update({f"param.{k}": p.detach() for k, p in runner.policy.named_parameters()})
    return out


def _runners(config: ModelConfig, data_dir: str, algo: dict) -> dict[str, _Runner]:
    """One quickstart DAgger runner per variant, built alike (the same seeds)."""
    return {k: _Runner(config, data_dir, algo["num_envs"], algo["rollout_steps"], old=False,
                       dagger_replay=algo["dagger_replay"]) for k in VARIANTS}


def check(config: ModelConfig, data_dir: str, algo: dict, iters: int) -> int:
    runners = _runners(config, data_dir, algo)
    compared = 0
    for i in range(iters):
        for k, r in runners.items():
            use(k)
            r.iteration(record=False)
        a, b = (_tensors(r) for r in runners.values())
        if a.keys() != b.keys():
            raise SystemExit(f"iteration {i}: the two runners hold different tensors")
        for name in a:
            if a[name].shape != b[name].shape or not torch.equal(a[name], b[name]):
                raise SystemExit(f"iteration {i}: {name} differs between before and after")
        compared += len(a)
    for r in runners.values():
        r.envs.close()
    use("after")
    return compared


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=12, help="recorded iterations per variant (after --warmup)")
    ap.add_argument("--warmup", type=int, default=6, help="unrecorded iterations first (scene parsing, allocator)")
    ap.add_argument("--check", type=int, default=4, help="DAgger iterations compared bit for bit first (0: none)")
    ap.add_argument("--data_dir", default="data/quickstart")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    qs = yaml.safe_load(open(ROOT / "configs/quickstart.yaml"))["model"]
    config, algo = ModelConfig(**qs["config"]), qs["algo"]
    if args.check:
        n = check(config, args.data_dir, algo, args.check)
        print(f"bitwise: {args.check} DAgger iterations, {n} tensors compared with torch.equal, all equal")
    load_before = os.getloadavg()
    runners = _runners(config, args.data_dir, algo)
    for i in range(args.warmup + args.iters):
        for k, r in runners.items():
            use(k)
            r.iteration(record=i >= args.warmup)
    use("after")
    label = (f"quickstart DAgger step ({algo['num_envs']} envs × {algo['rollout_steps']} steps, "
             f"{algo['dagger_replay']} replay)")
    print_ab_table([(label, {k: r.row(k) for k, r in runners.items()}, args.iters)], args.threads, load_before,
                   rollout=True)


if __name__ == "__main__":
    main()
