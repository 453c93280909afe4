"""scripts/profile_onnx_step.py: its op table is onnxruntime's own count of the exported step's nodes."""

import importlib.util
import logging
from pathlib import Path

import pytest

from gmn.models.config import ModelConfig

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("profile_onnx_step", ROOT / "scripts" / "profile_onnx_step.py")
prof = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(prof)

TINY = dict(d_model=16, spatial_layers=1, temporal_layers=1, memory_length=4, memory_mode="stream", attention_heads=2,
            d_state=4, expand=1, visual_channels=8, action_embedding=4, fusion_channels=4, lstm_hidden=32, lstm_layers=1)
STEPS = 3


@pytest.fixture(scope="module", params=[None, "all"], ids=["float32", "int8_all"])
def profiled(request):
    root, level = logging.getLogger(), logging.getLogger().level
    root.setLevel(logging.ERROR)  # onnxruntime.quantization's pre-processing hint, as the script does
    try:
        return request.param, prof.kernel_times(ModelConfig(**TINY), request.param, STEPS, threads=1)
    finally:
        root.setLevel(level)


def test_every_node_runs_once_per_step_and_has_kernel_time(profiled):
    _, (by_op, calls, by_node) = profiled
    assert by_node and sum(calls.values()) == STEPS * len(by_node)  # no control flow: each node once a step
    assert all(n % STEPS == 0 for n in calls.values())
    assert sum(by_op.values()) == sum(by_node.values()) > 0


def test_the_quantized_export_runs_int8_products(profiled):
    quantize, (by_op, _, _) = profiled
    int8_ops = {"DynamicQuantizeLSTM", "DynamicQuantizeMatMul", "MatMulInteger"}
    if quantize is None:
        assert "LSTM" in by_op and not int8_ops & set(by_op)
    else:
        assert "DynamicQuantizeLSTM" in by_op and "LSTM" not in by_op
