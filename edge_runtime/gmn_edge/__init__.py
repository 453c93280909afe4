"""gmn-edge: run an exported Graph-MambaNav policy on a CPU-only robot (numpy + onnxruntime + OpenCV)."""

__version__ = "0.1.0"
