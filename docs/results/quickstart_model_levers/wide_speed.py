# The quickstart's DAgger step (1 replay), shipped model vs wider ones, alternating iterations; 1 thread.
import os, sys, yaml, statistics, torch
sys.path.insert(0, "scripts")
torch.set_num_threads(1)
from bench_train import _Runner
from gmn.models.config import ModelConfig
qs = yaml.safe_load(open("configs/quickstart.yaml"))["model"]["config"]
arms = {"shipped": {}, "lstm256": {"lstm_hidden": 256}, "lstm256+fusion32": {"lstm_hidden": 256, "fusion_channels": 32},
        "d96": {"d_model": 96}}
runners = {k: _Runner(ModelConfig(**{**qs, **v}), "data/quickstart", 16, 16, old=False, dagger_replay=1) for k, v in arms.items()}
for i in range(8):
    for r in runners.values():
        r.iteration(record=i >= 3)
print("load", open("/proc/loadavg").read().split()[:3])
for k, r in runners.items():
    row = r.row(k)
    print(f"{k:18s} params {row['params_M']:.2f} M  {row['sps']:.0f} env steps/s  rollout {row['rollout_sps']:.0f}  update {row['update_s']*1000:.0f} ms")
