"""scripts/bench_bounds.py: its work counts are the ones gmn reports, its rates are real measurements."""

import importlib.util
from pathlib import Path

import torch

from gmn.models.build import build_policy
from gmn.models.info import step_flops

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("bench_bounds", ROOT / "scripts" / "bench_bounds.py")
bounds = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bounds)

def test_count_is_two_flops_per_multiply_add():
    a, b = torch.randn(3, 4), torch.randn(4, 5)
    assert bounds.count(lambda: a @ b) == 2 * 3 * 4 * 5


def test_step_work_is_gmn_model_infos_count_and_the_weight_bytes(tiny_config):
    config = tiny_config
    flops, size, seconds = bounds.step_work(config, [1], reps=2)
    torch.manual_seed(0)
    policy = build_policy(config).eval()
    assert flops == step_flops(policy)
    assert size == sum(p.numel() * 4 for p in policy.parameters())
    assert set(seconds) == {1} and seconds[1] > 0


def test_train_work_counts_the_rollout_and_each_updates_forward_and_backward(tiny_bench, tiny_config):
    config = tiny_config
    rollout = bounds.train_work(config, str(tiny_bench), 2, 4, updates=0)
    forward = bounds.train_work(config, str(tiny_bench), 2, 4, updates=1, backward=False) - rollout
    both = bounds.train_work(config, str(tiny_bench), 2, 4, updates=1) - rollout
    twice = bounds.train_work(config, str(tiny_bench), 2, 4, updates=2) - rollout
    assert rollout > 0 and forward > 0
    assert both > 1.5 * forward  # the backward is counted: weight gradients at least (≈ 1x the forward)
    assert abs(twice - 2 * both) <= 0.01 * both  # a replay adds one more forward + backward


def test_the_rates_are_measured(tmp_path):
    assert bounds.torch_gflops((16, 16, 16), 1, reps=2) > 0
    assert bounds.ort_gflops((16, 16, 16), 1, reps=2) > 0
    assert bounds.ort_gflops((16, 16, 16), 1, reps=2, int8=True) > 0
