"""scripts/profile_onnx_step.py: its op table is onnxruntime's own count of the exported step's nodes."""

import importlib.util
import logging
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("profile_onnx_step", ROOT / "scripts" / "profile_onnx_step.py")
prof = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(prof)

STEPS = 3
INT8_OPS = {"DynamicQuantizeLSTM", "DynamicQuantizeMatMul", "MatMulInteger"}


@pytest.mark.parametrize("quantize", [None, "all"], ids=["float32", "int8_all"])
def test_every_node_runs_once_per_step_and_the_products_are_the_exports(quantize, tiny_config):
    root, level = logging.getLogger(), logging.getLogger().level
    root.setLevel(logging.ERROR)  # onnxruntime.quantization's pre-processing hint, as the script does
    try:
        by_op, calls, by_node = prof.kernel_times(tiny_config, quantize, STEPS, threads=1)
    finally:
        root.setLevel(level)
    assert by_node and sum(calls.values()) == STEPS * len(by_node)  # no control flow: each node once a step
    assert all(n % STEPS == 0 for n in calls.values())
    assert sum(by_op.values()) == sum(by_node.values()) > 0
    if quantize is None:
        assert "LSTM" in by_op and not INT8_OPS & set(by_op)
    else:
        assert "DynamicQuantizeLSTM" in by_op and "LSTM" not in by_op
