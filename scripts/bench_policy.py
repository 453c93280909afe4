"""Per-step CPU latency of the policy: window vs stream memory, paper size vs a small size.

    .venv/bin/python scripts/bench_policy.py                 # the default table
    .venv/bin/python scripts/bench_policy.py --threads 2 --repeats 20 --batch 1 16

Every row times ``policy.step`` at the steady state (full memory, see gmn.models.info) under
``torch.no_grad`` in eval mode: ``--warmup`` untimed calls, then the median of ``--repeats``
timed calls. Params and FLOPs (matmuls and convolutions, FlopCounterMode, batch 1) come from
gmn.models.info. Numbers depend on the machine and its load: say which machine when you quote them.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import gmn  # noqa: F401  first, before torch: gmn's MKL dispatch (gmn/mkl_dispatch.py)
import torch

from gmn.models.build import build_policy
from gmn.models.config import ModelConfig
from gmn.models.info import count_parameters, steady_state, step_flops

SIZES = {
    "paper": {},  # d = 256, T = 35, LSTM 512, L_s = L_t = 2
    "small": dict(d_model=64, lstm_hidden=128, memory_length=16),
}


def time_step(policy, batch_size: int, warmup: int, repeats: int) -> float:
    """Median seconds of one steady-state step."""
    obs, state = steady_state(policy, batch_size)
    with torch.no_grad():
        for _ in range(warmup):
            policy.step(obs, state)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            policy.step(obs, state)
            times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1)")
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 16])
    parser.add_argument("--modes", nargs="+", default=["window", "stream"])
    parser.add_argument("--sizes", nargs="+", default=list(SIZES), choices=list(SIZES))
    parser.add_argument("--sequence-model", default="mamba", choices=["mamba", "transformer"])
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"# CPU: {platform.processor() or platform.machine()}, torch {torch.__version__}, "
          f"threads {torch.get_num_threads()}, median of {args.repeats} after {args.warmup} warm-up")
    header = f"{'size':<6} {'model':<11} {'memory':<10} {'params (M)':>10} {'GFLOPs/step':>11}"
    header += "".join(f" {'ms @ B=' + str(b):>11}" for b in args.batch)
    print(header)
    print("-" * len(header))
    for size in args.sizes:
        for mode in args.modes:
            if mode == "stream" and args.sequence_model == "transformer":
                continue
            torch.manual_seed(0)
            config = ModelConfig(memory_mode=mode, sequence_model=args.sequence_model, **SIZES[size])
            policy = build_policy(config).eval()
            params = count_parameters(policy)["trainable"] / 1e6
            gflops = step_flops(policy) / 1e9
            row = f"{size:<6} {args.sequence_model:<11} {mode:<10} {params:>10.2f} {gflops:>11.3f}"
            for b in args.batch:
                row += f" {time_step(policy, b, args.warmup, args.repeats) * 1e3:>11.1f}"
            print(row, flush=True)


if __name__ == "__main__":
    main()
