"""Affinity priors A (paper §I, §IV-B; docs/priors.md).

A is an N×N float32 matrix over the vocabulary's categories, symmetric, in [0, 1], with diagonal
1. It initialises the edge features ``e_ij = φ_edge(A[i, j])`` of the local branch and orders the
nodes of the global scan by ``A[i, i*]``. Sources:

- ``"llm"``: the shipped LLM-derived matrix ``priors/llm_<vocabulary>.json`` (the paper's prompt
  answered once per unordered pair; provenance inside the file; ``scripts/llm_affinity.py``
  regenerates it against any OpenAI-compatible endpoint);
- ``"cooccurrence"``: ``priors/cooccurrence_<vocabulary>.json``, estimated from training scenes by
  :func:`cooccurrence_prior` (``python -m gmn.data.priors --data-dir <root>`` writes it);
- a path to an ``.npy`` (rows and columns in vocabulary order) or a ``.json`` file
  ``{"categories": [...], "matrix": [[...]]}`` (reordered by name to the vocabulary's order).

Plus the paper's studies: :func:`corrupt_prior` (Table V noise), :func:`relation_variance`
(Fig. 5), :func:`random_prior` (the F-R / L-R edge variants of Table IV).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
from pathlib import Path

import numpy as np

from gmn.data.scenes import floorplan_split, read_splits
from gmn.data.vocabulary import Vocabulary, load_vocabulary

PRIOR_DIR = Path(__file__).parent / "priors"

# Tolerance of the symmetry / diagonal checks: JSON files round to a few decimals, float32 keeps ~7.
_ATOL = 1e-5

# Default radius of the co-occurrence estimate: the prompt's "within a few meters". 3 m spans a
# kitchen counter run or a sofa-TV-coffee-table group but not two ends of a large living room.
COOCCURRENCE_RADIUS = 3.0


def validate_prior(A: np.ndarray, source: str, n: int | None = None) -> np.ndarray:
    """Check that ``A`` is an affinity prior and return it as float32.

    Expected: shape (n, n) (any square shape when n is None), finite, entries in [0, 1],
    symmetric and diagonal 1, each to 1e-5. ValueError names ``source`` and what was expected.
    """
    A = np.asarray(A)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or (n is not None and A.shape[0] != n):
        want = f"({n}, {n})" if n is not None else "(N, N)"
        raise ValueError(f"affinity prior {source}: expected shape {want}, got {A.shape}")
    if not np.issubdtype(A.dtype, np.number):
        raise ValueError(f"affinity prior {source}: expected numbers, got dtype {A.dtype}")
    A = A.astype(np.float64)
    if not np.isfinite(A).all():
        raise ValueError(f"affinity prior {source}: expected finite entries, found NaN or inf")
    if A.min() < 0.0 or A.max() > 1.0:
        raise ValueError(f"affinity prior {source}: expected entries in [0, 1], got range [{A.min():.4g}, {A.max():.4g}]")
    asym = np.abs(A - A.T).max()
    if asym > _ATOL:
        i, j = np.unravel_index(np.abs(A - A.T).argmax(), A.shape)
        raise ValueError(f"affinity prior {source}: expected a symmetric matrix, A[{i},{j}]={A[i, j]:.4g} "
                         f"but A[{j},{i}]={A[j, i]:.4g}")
    diag_err = np.abs(np.diag(A) - 1.0)
    if diag_err.max() > _ATOL:
        i = int(diag_err.argmax())
        raise ValueError(f"affinity prior {source}: expected diagonal 1, got A[{i},{i}]={A[i, i]:.4g}")
    # Remove the rounding asymmetry so every consumer sees an exactly symmetric matrix.
    A = 0.5 * (A + A.T)
    np.fill_diagonal(A, 1.0)
    return A.astype(np.float32)


def _read_json_prior(path: Path, vocab: Vocabulary) -> np.ndarray:
    source = repr(str(path))
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"affinity prior {source}: not valid JSON ({e})") from None
    if not isinstance(d, dict) or "categories" not in d or "matrix" not in d:
        raise ValueError(f"affinity prior {source}: expected a JSON object with keys 'categories' and 'matrix'")
    cats = list(d["categories"])
    if len(set(cats)) != len(cats):
        raise ValueError(f"affinity prior {source}: duplicate categories")
    try:
        M = np.asarray(d["matrix"], dtype=np.float64)
    except (ValueError, TypeError):
        raise ValueError(f"affinity prior {source}: 'matrix' must be a list of equal-length lists of numbers") from None
    M = validate_prior(M, source, n=len(cats))
    missing = [c for c in vocab.categories if c not in cats]
    if missing:
        raise ValueError(f"affinity prior {source}: no rows for categories {missing} of vocabulary {vocab.name!r}")
    idx = [cats.index(c) for c in vocab.categories]
    return M[np.ix_(idx, idx)]


def _shipped(kind: str, vocab: Vocabulary) -> Path | None:
    """The shipped file of ``kind`` for ``vocab``: its own, else one whose categories cover it."""
    own = PRIOR_DIR / f"{kind}_{vocab.name}.json"
    if own.is_file():
        return own
    for path in sorted(PRIOR_DIR.glob(f"{kind}_*.json")):
        if set(vocab.categories) <= set(json.loads(path.read_text())["categories"]):
            return path
    return None


def load_prior(name_or_path: str, vocab: Vocabulary) -> np.ndarray:
    """The affinity prior A for ``vocab``: (N, N) float32, symmetric, in [0, 1], diagonal 1.

    ``name_or_path``: ``"llm"``, ``"cooccurrence"``, or a ``.npy`` / ``.json`` path.
    """
    if name_or_path in ("llm", "cooccurrence"):
        path = _shipped(name_or_path, vocab)
        if path is None:
            if name_or_path == "llm":
                raise ValueError(
                    f"affinity prior 'llm': no shipped LLM matrix covers vocabulary {vocab.name!r}; generate one with "
                    f"`python scripts/llm_affinity.py --vocabulary <vocab.json> --base-url ... --model ...` "
                    f"and pass its path"
                )
            raise ValueError(
                f"affinity prior 'cooccurrence': no estimate for vocabulary {vocab.name!r} in {PRIOR_DIR}; run "
                f"`python -m gmn.data.priors --data-dir <offline data root> --vocabulary {vocab.name}` "
                f"to estimate it from the training scenes (or pass a path)"
            )
        return _read_json_prior(path, vocab)
    path = Path(name_or_path)
    if not path.is_file():
        raise ValueError(f"affinity prior {name_or_path!r}: expected 'llm', 'cooccurrence' or a path to an "
                         ".npy / .json file, and no such file exists")
    if path.suffix == ".npy":
        return validate_prior(np.load(path), repr(str(path)), n=len(vocab))
    if path.suffix == ".json":
        return _read_json_prior(path, vocab)
    raise ValueError(f"affinity prior {str(path)!r}: expected a .npy or .json file")


def _check_square(A: np.ndarray, name: str) -> np.ndarray:
    A = np.asarray(A)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"{name}: expected a square (N, N) matrix, got shape {A.shape}")
    return A


def corrupt_prior(A: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """The paper's noisy-prior study (Table V): replace ``fraction`` of the off-diagonal pairs by U[0,1].

    Exactly ``round(fraction · N(N-1)/2)`` unordered pairs i<j, drawn without replacement, get a
    fresh U[0,1] value written to both A[i,j] and A[j,i], so the result stays symmetric; the
    diagonal stays 1. Deterministic in ``seed``; ``A`` is not modified.
    """
    A = _check_square(A, "corrupt_prior A")
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"corrupt_prior fraction={fraction!r}: expected a fraction in [0, 1]")
    n = A.shape[0]
    iu, ju = np.triu_indices(n, k=1)  # the N(N-1)/2 unordered pairs
    k = int(round(fraction * len(iu)))
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(iu), size=k, replace=False)
    values = rng.uniform(0.0, 1.0, size=k).astype(np.float32)
    out = np.array(A, dtype=np.float32, copy=True)
    out[iu[pick], ju[pick]] = values
    out[ju[pick], iu[pick]] = values
    np.fill_diagonal(out, 1.0)
    return out


def relation_variance(A: np.ndarray) -> np.ndarray:
    """Per-target relation variance (paper Fig. 5): (N,) float32.

    Definition (the paper gives none): the population variance (ddof=0) of row i without its
    diagonal, ``var_{j≠i} A[i, j]``. The diagonal is excluded because it is 1 by construction and
    would dominate; row i is what the target-aware order of target i sorts, so a low variance
    means the prior barely distinguishes the other objects when searching for i.
    """
    A = _check_square(A, "relation_variance A").astype(np.float64)
    n = A.shape[0]
    if n < 2:
        raise ValueError(f"relation_variance A: expected N >= 2 categories, got shape {A.shape}")
    off = A[~np.eye(n, dtype=bool)].reshape(n, n - 1)  # (N, N-1), row i without A[i, i]
    return off.var(axis=1).astype(np.float32)


def random_prior(N: int, seed: int) -> np.ndarray:
    """A symmetric U[0,1] matrix with diagonal 1 (the F-R / L-R edge-prior variants, paper Table IV)."""
    if N < 1:
        raise ValueError(f"random_prior N={N!r}: expected an integer >= 1")
    rng = np.random.default_rng(seed)
    upper = np.triu(rng.uniform(0.0, 1.0, size=(N, N)), k=1)
    A = (upper + upper.T).astype(np.float32)
    np.fill_diagonal(A, 1.0)
    return A


# --------------------------------------------------------------------------- co-occurrence

def scene_objects(scene_dir: str | Path) -> list[tuple[str, np.ndarray]]:
    """(objectType, (x, y, z) position) of every object in ``<scene_dir>/metadata.json``.

    Accepts AI2-THOR's ``{"objects": [{"objectType", "objectId", "position": {"x","y","z"}}, ...]}``
    or a bare list of such objects; the type may also be given as ``"type"`` or taken from the
    objectId (``"Type|x|y|z"``), the position as ``{"x","y","z"}`` or ``[x, y, z]``.
    """
    path = Path(scene_dir) / "metadata.json"
    if not path.is_file():
        raise ValueError(f"scene {str(scene_dir)!r}: no metadata.json")
    d = json.loads(path.read_text())
    objects = d.get("objects") if isinstance(d, dict) else d
    if not isinstance(objects, list):
        raise ValueError(f"{str(path)!r}: expected a list of objects or a dict with key 'objects'")
    out = []
    for k, obj in enumerate(objects):
        otype = obj.get("objectType") or obj.get("type")
        oid = obj.get("objectId") or obj.get("id")
        if otype is None and isinstance(oid, str):
            otype = oid.split("|")[0]
        pos = obj.get("position")
        if isinstance(pos, dict):
            pos = [pos.get("x"), pos.get("y"), pos.get("z")]
        if otype is None or pos is None or len(pos) != 3 or any(p is None for p in pos):
            raise ValueError(f"{str(path)!r} object {k}: expected 'objectType' and a 'position' {{x, y, z}}, got {obj}")
        out.append((str(otype), np.asarray(pos, dtype=np.float64)))
    return out


def training_scenes(data_dir: str | Path) -> list[str]:
    """The training scene names of an offline data root, in the same rules as ``gmn.data.scenes``.

    ``<data_dir>/splits.json``'s ``"train"`` list when present (our generated benchmark); else the
    field's FloorPlan rule (``FloorPlan{offset + k}``, k = 1..20 is train), so that the real
    AI2-THOR offline data's val/test scenes never enter an estimate.
    """
    data_dir = Path(data_dir)
    splits = read_splits(data_dir)
    if splits is not None:
        return splits["train"]
    scenes = sorted((p.name for p in data_dir.glob("FloorPlan*")
                     if p.is_dir() and floorplan_split(p.name) == "train"),
                    key=lambda n: (len(n), n))
    if not scenes:
        raise ValueError(f"offline data {str(data_dir)!r}: no splits.json and no training FloorPlan* scene folders "
                         "(FloorPlan{offset + k}, k = 1..20)")
    return scenes


def cooccurrence_prior(
    data_dir: str,
    vocab: Vocabulary,
    scenes: list[str] | None = None,
    radius: float = COOCCURRENCE_RADIUS,
) -> np.ndarray:
    """Affinity prior estimated from the objects of training scenes (docs/priors.md): (N, N) float32.

    For categories a ≠ b, over the scenes (default: :func:`training_scenes`, never val/test, so
    the prior carries no validation- or test-scene information):

        A[a, b] = #{scenes where some instance of a is within ``radius`` m of some instance of b}
                  / #{scenes where a or b is present}

    i.e. the probability that a and b are close, given that a scene contains either of them. The
    denominator counts scenes with *either* (not both) so that pairs that live in different rooms
    (toaster / alarm clock) get 0 rather than an undefined 0/0, and a pair that is close whenever
    both occur but rarely co-occurs is not rated 1. Distance is 3-D Euclidean between object
    centres. Symmetric by construction, in [0, 1], diagonal 1; a pair never seen gets 0.
    """
    if radius <= 0:
        raise ValueError(f"cooccurrence_prior radius={radius!r}: expected a positive distance in meters")
    scenes = training_scenes(data_dir) if scenes is None else list(scenes)
    if not scenes:
        raise ValueError("cooccurrence_prior scenes: expected at least one scene name")
    n = len(vocab)
    index = {c: i for i, c in enumerate(vocab.categories)}
    close = np.zeros((n, n))    # scenes where a and b are within radius
    either = np.zeros((n, n))   # scenes where a or b is present
    for scene in scenes:
        positions: dict[int, list[np.ndarray]] = {}
        for otype, pos in scene_objects(Path(data_dir) / scene):
            if otype in index:  # objects outside the vocabulary (furniture, ...) are ignored
                positions.setdefault(index[otype], []).append(pos)
        present = np.zeros(n, dtype=bool)
        present[list(positions)] = True
        either += present[:, None] | present[None, :]
        pts = {i: np.stack(p) for i, p in positions.items()}  # (instances, 3)
        for a in pts:
            for b in pts:
                if a < b:
                    d = np.linalg.norm(pts[a][:, None, :] - pts[b][None, :, :], axis=-1)  # (na, nb)
                    if d.min() <= radius:
                        close[a, b] += 1
                        close[b, a] += 1
    A = np.divide(close, either, out=np.zeros((n, n)), where=either > 0)
    np.fill_diagonal(A, 1.0)
    return A.astype(np.float32)


def save_prior(path: str | Path, A: np.ndarray, vocab: Vocabulary, **provenance) -> Path:
    """Write ``{"categories", "matrix", **provenance}`` atomically (the format :func:`load_prior` reads)."""
    path = Path(path)
    A = validate_prior(A, repr(str(path)), n=len(vocab))
    doc = {"categories": list(vocab.categories), "matrix": [[round(float(x), 4) for x in row] for row in A],
           **provenance}
    # One matrix row per line, so the file reads (and diffs) as a table.
    items = []
    for key, value in doc.items():
        if key == "matrix":
            rows = ",\n".join("  " + json.dumps(row) for row in value)
            items.append(f' "matrix": [\n{rows}\n ]')
        else:
            items.append(f" {json.dumps(key)}: {json.dumps(value)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("{\n" + ",\n".join(items) + "\n}\n")
    os.replace(tmp, path)
    return path


def main(argv: list[str] | None = None) -> None:
    """``python -m gmn.data.priors --data-dir <root>``: estimate and save the co-occurrence prior."""
    p = argparse.ArgumentParser(description="Estimate the co-occurrence affinity prior from training scenes.")
    p.add_argument("--data-dir", required=True, help="offline data root (FloorPlan*/metadata.json, splits.json)")
    p.add_argument("--vocabulary", default="ai2thor", help="vocabulary name or JSON path")
    p.add_argument("--radius", type=float, default=COOCCURRENCE_RADIUS, help="'close' distance in meters")
    p.add_argument("--out", default=None, help="output JSON (default: the shipped cooccurrence_<vocab>.json)")
    args = p.parse_args(argv)
    vocab = load_vocabulary(args.vocabulary)
    scenes = training_scenes(args.data_dir)
    A = cooccurrence_prior(args.data_dir, vocab, scenes, radius=args.radius)
    out = Path(args.out) if args.out else PRIOR_DIR / f"cooccurrence_{vocab.name}.json"
    save_prior(out, A, vocab, method=f"P(within {args.radius} m | either present) over training scenes",
               data_dir=str(args.data_dir), scenes=scenes, radius=args.radius,
               date=datetime.date.today().isoformat())
    rv = relation_variance(A)
    print(f"wrote {out}: {len(scenes)} scenes, {A.shape}, mean off-diagonal "
          f"{A[~np.eye(len(A), dtype=bool)].mean():.3f}, relation variance mean {rv.mean():.4f}")


if __name__ == "__main__":
    main()
