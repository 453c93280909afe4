"""The edge runtime imports and runs with torch (and gmn, export, transformers) blocked."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

EDGE_ROOT = Path(__file__).resolve().parents[2] / "edge_runtime"

BLOCKER = textwrap.dedent("""
    import sys
    BLOCKED = ("torch", "torchvision", "gmn", "export", "transformers", "lightning", "h5py", "onnx")

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"blocked import of {name!r}: the edge runtime must not need it")
            return None

    sys.meta_path.insert(0, Block())
    sys.path.insert(0, ROOT)
    try:
        import torch  # noqa: F401
        raise SystemExit("the blocker does not work")
    except ImportError:
        pass
    from gmn_edge.cli import main
    code = main(ARGV)
    bad = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    assert not bad, bad
    sys.exit(code)
""")


def run_blocked(argv: list[str], timeout: float = 60) -> subprocess.CompletedProcess:
    script = f"ROOT = {str(EDGE_ROOT)!r}\nARGV = {argv!r}\n" + BLOCKER
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout)


def test_import_and_run_with_torch_blocked_over_udp(model_dir, frames_dir):
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.settimeout(5.0)
    port = receiver.getsockname()[1]
    try:
        proc = run_blocked(["run", "--model", str(model_dir), "--camera", str(frames_dir), "--actuator",
                            f"udp://127.0.0.1:{port}", "--target", "Fridge", "--max-steps", "3"])
        messages = []
        receiver.settimeout(0.5)
        try:
            while True:
                messages.append(json.loads(receiver.recv(65536)))
        except socket.timeout:
            pass
    finally:
        receiver.close()
    assert proc.returncode in (0, 1), proc.stderr  # Done or the 3-step limit; not a fault
    actions = [m for m in messages if m["action"] != "Stop"]
    assert 1 <= len(actions) <= 3 and [m["step"] for m in actions] == list(range(len(actions)))
    assert messages[-1]["action"] == "Stop" and messages[-1]["primitive"] == {"type": "stop"}
    assert messages[-1]["reason"] in ("done", "step_limit")
    for m in actions:
        assert m["primitive"]["type"] in ("move", "rotate", "pitch", "stop")


def test_info_with_torch_blocked(model_dir):
    proc = run_blocked(["info", "--model", str(model_dir)])
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["categories"] == 22 and info["memory_mode"] == "stream" and "scan_ssm" in info["state"]
    assert info["quantization"] is None  # a float32 export
