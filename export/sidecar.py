"""The JSON sidecar ``gmn_model.json`` that travels with the ONNX files (schema version 2).

It is the contract between ``gmn export`` and the edge runtime (``gmn_edge.model`` reads it
without torch or gmn): names, shapes and dtypes of every model input and output, the recurrent
state pairs with their initial values and update rule, the vocabulary, the actions, the image
preprocessing, the model config and the verification figures. Shapes use the string ``"B"`` for
the batch dimension (dynamic in every exported model, verified at two sizes). The file name, the
schema version and the digest are ``gmn_edge.sidecar``'s, shared with the reader.

Top-level keys::

    schema_version   int, SIDECAR_SCHEMA_VERSION
    format           "gmn-edge-model"
    models           {"policy": M, "resnet": M, "detector": M (optional)}
                     M = {file, sha256, bytes, external_data: [], inputs: [IO], outputs: [IO], ...}
                     IO = {name, shape: [int | "B"], dtype: "float32" | "int64" | "uint8"}
    observation      [{name, shape, dtype, source}]: the observation inputs the policy graph
                     reads, in its input order (what the runtime feeds; the no-graph baseline
                     lists only resnet); source: where it comes from ("resnet:feature_map", ...)
    state            [{name, input, output | null, shape, dtype, initial, update}]
                     update: "output" (feed back ``output``) | "one_hot_action" (the runtime
                     writes the one-hot of the chosen action; ``step`` does not produce it)
    vocabulary       {name, categories, room_types}
    actions          ["MoveAhead", ...]; done_action: index of Done
    preprocessing    per perception model: image layout, size, colour, resize, normalisation
    model_config     the ModelConfig the policy was built from
    checkpoint       {path, schema_version, env_steps}
    sampling         {temperature, done_offset}: the checkpoint's evaluation.sample_temperature and
                     sample_done_offset, the defaults of ``gmn-edge run --sample`` (optional: (1, 0))
    verification     parity figures measured at export time
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from gmn_edge.sidecar import BATCH, FORMAT, SIDECAR_NAME, SIDECAR_SCHEMA_VERSION, sampling_settings, sha256_file  # noqa: F401 - re-exported

REQUIRED_KEYS = ("schema_version", "format", "models", "observation", "state", "vocabulary", "actions",
                 "done_action", "preprocessing", "model_config")


def onnx_io(path: str | os.PathLike) -> tuple[list[dict], list[dict]]:
    """(inputs, outputs) of an ONNX file as sidecar IO entries, read from the graph itself.

    A symbolic dimension keeps its name (the exporter names the batch dim ``"B"``)."""
    import onnx

    model = onnx.load(str(path), load_external_data=False)
    dtype_names = {onnx.TensorProto.FLOAT: "float32", onnx.TensorProto.INT64: "int64", onnx.TensorProto.UINT8: "uint8"}

    def entry(v) -> dict:
        t = v.type.tensor_type
        if t.elem_type not in dtype_names:
            raise ValueError(f"{path}: {v.name} has ONNX element type {t.elem_type}, expected float32, int64 or uint8")
        shape = [d.dim_value if d.HasField("dim_value") else (d.dim_param or "?") for d in t.shape.dim]
        return {"name": v.name, "shape": shape, "dtype": dtype_names[t.elem_type]}

    init_names = {i.name for i in model.graph.initializer}
    inputs = [entry(v) for v in model.graph.input if v.name not in init_names]
    return inputs, [entry(v) for v in model.graph.output]


def external_data_files(path: str | os.PathLike) -> list[str]:
    """Files an ONNX model keeps its weights in besides itself (empty for a single-file model)."""
    import onnx
    from onnx.external_data_helper import uses_external_data

    model = onnx.load(str(path), load_external_data=False)
    files = set()
    for tensor in model.graph.initializer:
        if uses_external_data(tensor):
            files.update(e.value for e in tensor.external_data if e.key == "location")
    return sorted(files)


def model_entry(path: str | os.PathLike, **extra: Any) -> dict:
    """The sidecar entry of one ONNX file: file name, digest, size, external data, IO from the graph."""
    path = Path(path)
    inputs, outputs = onnx_io(path)
    return {"file": path.name, "sha256": sha256_file(path), "bytes": path.stat().st_size,
            "external_data": external_data_files(path), "inputs": inputs, "outputs": outputs, **extra}


def validate_sidecar(sidecar: dict, source: str = "sidecar") -> None:
    """ValueError naming the key unless ``sidecar`` has the schema-2 structure."""
    if not isinstance(sidecar, dict):
        raise ValueError(f"{source}: expected a JSON object, got {type(sidecar).__name__}")
    missing = [k for k in REQUIRED_KEYS if k not in sidecar]
    if missing:
        raise ValueError(f"{source}: missing keys {missing}")
    if sidecar["schema_version"] != SIDECAR_SCHEMA_VERSION:
        raise ValueError(f"{source}: schema_version={sidecar['schema_version']!r}, expected {SIDECAR_SCHEMA_VERSION}")
    if sidecar["format"] != FORMAT:
        raise ValueError(f"{source}: format={sidecar['format']!r}, expected {FORMAT!r}")
    if "policy" not in sidecar["models"]:
        raise ValueError(f"{source}: models has no 'policy' entry")
    policy_inputs = {io["name"]: io for io in sidecar["models"]["policy"]["inputs"]}
    policy_outputs = {io["name"] for io in sidecar["models"]["policy"]["outputs"]}
    for o in sidecar["observation"]:
        io = policy_inputs.get(o["name"])
        if io is None or (io["shape"], io["dtype"]) != (o["shape"], o["dtype"]):
            raise ValueError(f"{source}: observation input {o['name']!r} {o['dtype']} {o['shape']} is not a policy input "
                             f"of that shape and dtype")
    fed = {o["name"] for o in sidecar["observation"]} | {s["input"] for s in sidecar["state"]}
    if set(policy_inputs) - fed:
        raise ValueError(f"{source}: policy inputs {sorted(set(policy_inputs) - fed)} are neither observation nor state")
    for s in sidecar["state"]:
        if s["input"] not in policy_inputs:
            raise ValueError(f"{source}: state {s['name']!r} input {s['input']!r} is not a policy input")
        if s["update"] == "output" and s["output"] not in policy_outputs:
            raise ValueError(f"{source}: state {s['name']!r} output {s['output']!r} is not a policy output")
        if s["update"] not in ("output", "one_hot_action"):
            raise ValueError(f"{source}: state {s['name']!r} update={s['update']!r}, expected 'output' or 'one_hot_action'")
    n = len(sidecar["vocabulary"]["categories"])
    if not 0 <= sidecar["done_action"] < len(sidecar["actions"]):
        raise ValueError(f"{source}: done_action={sidecar['done_action']} outside actions {sidecar['actions']}")
    if n < 1:
        raise ValueError(f"{source}: vocabulary has no categories")
    try:
        sampling_settings(sidecar)
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None


def publish(tmp: str, path: str | os.PathLike) -> None:
    """Move a finished temp file into place, readable by all (mkstemp creates it 0600, and the
    folder is meant to be copied to a robot and read by another user)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def write_sidecar(out_dir: str | os.PathLike, sidecar: dict) -> Path:
    """Validate and write ``<out_dir>/gmn_model.json`` atomically."""
    validate_sidecar(sidecar)
    path = Path(out_dir) / SIDECAR_NAME
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(sidecar, f, indent=2)
            f.write("\n")
        publish(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def read_sidecar(model_dir: str | os.PathLike) -> dict:
    """Read and validate ``<model_dir>/gmn_model.json``."""
    path = Path(model_dir) / SIDECAR_NAME
    if not path.is_file():
        raise ValueError(f"{model_dir}: no {SIDECAR_NAME} (not a `gmn export` folder)")
    sidecar = json.loads(path.read_text())
    validate_sidecar(sidecar, str(path))
    return sidecar
