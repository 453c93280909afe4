"""``gmn export``: a checkpoint → a folder a CPU-only robot runs with ``gmn-edge`` (docs/export.md).

::

    gmn export --ckpt runs/x/checkpoints/last.ckpt --out exported/x [--detector path/to/detr]

writes ``policy.onnx`` (one step, every recurrent quantity an explicit input and output),
``resnet18.onnx`` and, with a local DETR, ``detector.onnx``, and ``gmn_model.json`` (the sidecar),
after checking onnxruntime against PyTorch over whole episodes with resets at two batch sizes.

Modules: ``onnx_export`` (the command), ``perception`` (ResNet-18 / DETR wrappers that export),
``sidecar`` (the JSON schema), ``verify`` (the parity checks).
"""
