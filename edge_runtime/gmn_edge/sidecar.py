"""The sidecar constants both sides share: ``gmn export`` writes ``gmn_model.json`` with them
(``export/sidecar.py``), the runtime reads it with them (``gmn_edge.model``). Defined here, in
the runtime, because the exporter may import ``gmn_edge`` but the runtime never imports gmn or
torch. The keys themselves are described in ``export/sidecar.py`` and docs/export.md.
"""

from __future__ import annotations

import hashlib
import math
import os

SIDECAR_NAME = "gmn_model.json"
SIDECAR_SCHEMA_VERSION = 2
"""Schema 2 lists the policy's observation inputs in ``observation``; schema 1 had a dict there
(input name -> source) and left their shapes to ``models.policy.inputs``."""
READABLE_SCHEMAS = (1, SIDECAR_SCHEMA_VERSION)
FORMAT = "gmn-edge-model"
BATCH = "B"  # the symbolic batch dimension in sidecar shapes


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in ``chunk``-byte blocks (the ONNX files are tens of MB)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def observation_inputs(sidecar: dict) -> list[dict]:
    """The policy's observation inputs ``[{name, shape, dtype, source}]``, in the graph's order.

    Schema 2 lists them. A schema-1 sidecar maps every observation name to its source; the graph
    may have dropped some (the no-graph baseline reads only ``resnet``), so its inputs are the
    policy inputs named in that map, with the shapes and dtypes the sidecar recorded for them."""
    observation = sidecar["observation"]
    if sidecar.get("schema_version") == 1 and isinstance(observation, dict):
        return [{**io, "source": observation[io["name"]]} for io in sidecar["models"]["policy"]["inputs"]
                if io["name"] in observation]
    return list(observation)


def check_sampling(temperature, done_offset, names: tuple[str, str] = ("temperature", "done_offset")) -> None:
    """ValueError naming the value (``names``: how the caller calls them) unless each one given is a finite
    number and the temperature > 0; None is not given. The one check of the sidecar, ``gmn-edge run``'s
    flags and ``gmn edge-sim``'s arguments."""
    for name, v, positive in ((names[0], temperature, True), (names[1], done_offset, False)):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
            raise ValueError(f"{name}={v!r}: expected a finite number{' > 0' if positive else ''}")


def sampling_settings(sidecar: dict) -> tuple[float, float]:
    """(temperature, Done-logit offset) a sampled robot draws with: the sidecar's ``sampling`` (what the
    checkpoint's ``gmn test`` plays, ``evaluation.sample_temperature`` / ``sample_done_offset``); (1, 0) for
    an export without it. ValueError naming the key when a value is not a finite number (temperature > 0)."""
    s = sidecar.get("sampling")
    if s is None:
        return 1.0, 0.0
    if not isinstance(s, dict):
        raise ValueError(f"sampling={s!r}: expected an object {{temperature, done_offset}}")
    t, off = s.get("temperature", 1.0), s.get("done_offset", 0.0)
    check_sampling(t, off, ("sampling.temperature", "sampling.done_offset"))
    return float(t), float(off)


def feature_mismatch(trained: dict, exported: dict) -> list[str]:
    """The feature-source fields (sidecar ``features``) where the exported perception differs from
    what the policy was trained on; a field the export does not produce (None) is not compared."""
    return sorted(k for k, v in exported.items() if v is not None and trained.get(k) != v)
