"""Parity of the exported models with PyTorch (run by ``gmn export``; docs/export.md, *Verification*).

``verify_policy`` plays whole synthetic episodes through the PyTorch ``step`` and through
onnxruntime side by side, at each batch size given (two: exporters can silently freeze a
dimension marked dynamic). Each row has a reset inside its episode, at a different step per row,
after the FIFO memory has wrapped for row 0. PyTorch's greedy actions drive both sides; the ONNX
side feeds its *own* state outputs back (as the robot does), so drift would accumulate. It fails
unless every ONNX argmax equals PyTorch's and logits and values agree within ``atol``; for an
int8 export (``exact_actions=False``) only the tolerance is enforced and the greedy-action
agreement is counted and reported. Any non-finite output, PyTorch's or ONNX's, fails the check
(a difference of NaN compares as "within tolerance" otherwise). An int8 detector is checked by
``verify_detector_agreement``: its detections against the float32 PyTorch detector's; a static int8
ResNet-18 by ``verify_resnet_int8``: its features' cosine to the float32 model's on held-out frames.
"""

from __future__ import annotations

import numpy as np
import torch

from gmn.observation import DET_FEATURE_DIM, OBS_KEYS, RESNET_SHAPE
from gmn_edge.model import make_session


class ParityError(RuntimeError):
    """The exported model disagrees with PyTorch."""


def synthetic_observations(num_nodes: int, steps: int, batch: int, seed: int = 0) -> list[dict[str, np.ndarray]]:
    """``steps`` observation dicts of (batch, ...) arrays: ReLU ResNet maps, ~40 % of categories
    detected per step with features, boxes and scores, a fixed target per row."""
    rng = np.random.default_rng(seed)
    target = rng.integers(0, num_nodes, batch).astype(np.int64)  # (B,)
    out = []
    for _ in range(steps):
        seen = (rng.random((batch, num_nodes)) < 0.4).astype(np.float32)  # (B, N)
        xy = rng.random((batch, num_nodes, 2)) * 0.5
        wh = rng.random((batch, num_nodes, 2)) * 0.5
        out.append({
            "resnet": np.maximum(rng.standard_normal((batch, *RESNET_SHAPE)), 0).astype(np.float32),  # (B, 512, 7, 7)
            "det_features": (rng.standard_normal((batch, num_nodes, DET_FEATURE_DIM)) * seen[..., None]).astype(np.float32),
            "det_boxes": (np.concatenate([xy, xy + wh], -1) * seen[..., None]).astype(np.float32),  # (B, N, 4)
            "det_scores": (rng.uniform(0.3, 1.0, (batch, num_nodes)) * seen).astype(np.float32),  # (B, N)
            "target": target.copy(),
        })
    return out


@torch.no_grad()
def verify_policy(policy, onnx_path: str, state_entries: list[dict], batch_sizes=(1, 2), steps: int | None = None,
                  atol: float = 1e-4, seed: int = 0, exact_actions: bool = True, rtol: float = 0.0,
                  min_action_agreement: float = 0.0) -> dict:
    """Returns ``{"batch_sizes", "steps", "resets", "max_abs_logit_diff", "max_abs_value_diff",
    "actions_agree", "actions_total", "atol"}``; raises ParityError on the first disagreement (step,
    row, both action choices, the difference). A step passes when |ONNX - PyTorch| ≤ atol + rtol ·
    max |PyTorch| for its logits and for its values; the whole run fails when fewer than
    ``min_action_agreement`` of its greedy actions agree (the int8 check)."""
    config = policy.config
    steps = steps if steps is not None else config.memory_length + 8
    session = make_session(onnx_path)
    graph_inputs = {i.name for i in session.get_inputs()}  # the no-graph baseline reads only resnet
    num_actions = config.num_actions
    worst_logit, worst_value = 0.0, 0.0
    agree = total = 0
    resets = {}
    for batch in batch_sizes:
        obs_seq = synthetic_observations(policy.num_nodes, steps, batch, seed=seed + batch)
        # Row r starts a new episode at step reset_at[r] (row 0 after the FIFO wrapped).
        reset_at = [min(steps - 2, config.memory_length + 3) if r == 0 else min(steps - 2, 2 + 3 * r) for r in range(batch)]
        resets[batch] = reset_at
        state = policy.initial_state(batch)
        onnx_state = {s["name"]: np.full([batch, *s["shape"][1:]], s["initial"], np.float32) for s in state_entries}
        for t, obs in enumerate(obs_seq):
            done = np.array([1.0 if t == reset_at[r] else 0.0 for r in range(batch)], np.float32)  # (B,)
            state = state.reset(torch.from_numpy(done))
            for s in state_entries:  # the runtime's reset: rows that start over take the initial value
                rows = done.astype(bool)
                onnx_state[s["name"]][rows] = s["initial"]
            logits, value, state = policy.step({k: torch.from_numpy(obs[k]) for k in OBS_KEYS}, state)
            feed = {k: obs[k] for k in OBS_KEYS if k in graph_inputs} | {s["input"]: onnx_state[s["name"]] for s in state_entries}
            names = [o.name for o in session.get_outputs()]
            out = dict(zip(names, session.run(None, feed)))
            where = f"{onnx_path}: batch {batch} step {t}"
            if not (torch.isfinite(logits).all() and torch.isfinite(value).all()):
                raise ParityError(f"{where}: the PyTorch policy itself produces non-finite outputs (logits "
                                  f"{logits.tolist()}, value {value.tolist()}): the checkpoint is not usable")
            bad = [n for n, v in out.items() if not np.all(np.isfinite(v))]
            if bad:
                raise ParityError(f"{where}: ONNX outputs {bad} are not finite")
            action = logits.argmax(-1)  # (B,) PyTorch's greedy choice drives both sides
            onnx_action = out["logits"].argmax(-1)
            dl = float(np.abs(out["logits"] - logits.numpy()).max())
            dv = float(np.abs(out["value"] - value.numpy()).max())
            worst_logit, worst_value = max(worst_logit, dl), max(worst_value, dv)
            same = onnx_action == action.numpy()
            agree, total = agree + int(same.sum()), total + int(same.size)
            tol_l = atol + rtol * float(np.abs(logits.numpy()).max())
            tol_v = atol + rtol * float(np.abs(value.numpy()).max())
            if (exact_actions and not same.all()) or not (dl <= tol_l and dv <= tol_v):  # NaN fails too
                raise ParityError(f"{where}: PyTorch actions {action.tolist()}, ONNX "
                                  f"{onnx_action.tolist()}, max |logit diff| {dl:.3g} (allowed {tol_l:.3g}), |value diff| {dv:.3g} "
                                  f"(allowed {tol_v:.3g})")
            state = state.with_action(action)
            for s in state_entries:
                if s["update"] == "output":
                    onnx_state[s["name"]] = out[s["output"]]
                else:  # one_hot_action
                    onnx_state[s["name"]] = np.eye(num_actions, dtype=np.float32)[onnx_action]
    if agree < min_action_agreement * total:
        raise ParityError(f"{onnx_path}: greedy actions agree on {agree}/{total} steps, fewer than "
                          f"{min_action_agreement:.0%} (max |logit diff| {worst_logit:.3g})")
    return {"batch_sizes": list(batch_sizes), "steps": steps, "resets": {str(k): v for k, v in resets.items()},
            "max_abs_logit_diff": worst_logit, "max_abs_value_diff": worst_value, "atol": atol, "rtol": rtol,
            "actions_agree": agree, "actions_total": total, "min_action_agreement": min_action_agreement}


@torch.no_grad()
def verify_image_model(module: torch.nn.Module, onnx_path: str, image_shape: tuple[int, int], batch_sizes=(1, 2),
                       atol: float = 1e-3, seed: int = 0) -> dict:
    """A perception model on random uint8 images at each batch size; max |diff| relative to the
    output scale must be within ``atol`` (conv stacks accumulate float error; 1e-3 of the scale)."""
    session = make_session(onnx_path)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for batch in batch_sizes:
        image = rng.integers(0, 256, (batch, *image_shape, 3), dtype=np.uint8)  # (B, H, W, 3)
        ref = module(torch.from_numpy(image))
        ref = ref if isinstance(ref, tuple) else (ref,)
        got = session.run(None, {session.get_inputs()[0].name: image})
        worst = max(worst, _check_outputs(onnx_path, session, ref, got, batch, atol))
    return {"batch_sizes": list(batch_sizes), "max_rel_diff": worst, "atol": atol}


def _check_outputs(onnx_path: str, session, ref, got, batch: int, atol: float | None) -> float:
    """ParityError unless every ONNX output matches PyTorch's (shape, finite, and with an ``atol``
    max |diff| / scale within it); returns the worst relative difference."""
    worst = 0.0
    for name, r, g in zip([o.name for o in session.get_outputs()], ref, got):
        r = r.numpy() if isinstance(r, torch.Tensor) else r
        if g.shape != r.shape:
            raise ParityError(f"{onnx_path}: {name} at batch {batch} has shape {g.shape}, PyTorch {r.shape}")
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(g))):
            raise ParityError(f"{onnx_path}: {name} at batch {batch} is not finite (PyTorch or ONNX)")
        rel = float(np.abs(g - r).max() / max(1.0, float(np.abs(r).max())))
        worst = max(worst, rel)
        if atol is not None and not rel <= atol:
            raise ParityError(f"{onnx_path}: {name} at batch {batch}: max |diff| / scale = {rel:.3g} > {atol}")
    return worst


def verify_roi_model(module: torch.nn.Module, onnx_path: str, image_shape: tuple[int, int], num_nodes: int,
                     batch_sizes=(1, 2), atol: float = 1e-3, seed: int = 0) -> dict:
    """The ResNet + ROI-feature model on random images and boxes (some categories undetected) at
    each batch size; max |diff| relative to each output's scale within ``atol``."""
    session = make_session(onnx_path)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for batch in batch_sizes:
        image = rng.integers(0, 256, (batch, *image_shape, 3), dtype=np.uint8)
        lo = rng.uniform(0.0, 0.6, (batch, num_nodes, 2))
        boxes = np.concatenate([lo, lo + rng.uniform(0.05, 0.4, (batch, num_nodes, 2))], -1).clip(0, 1).astype(np.float32)
        scores = (rng.uniform(size=(batch, num_nodes)) * (rng.uniform(size=(batch, num_nodes)) < 0.5)).astype(np.float32)
        with torch.no_grad():
            ref = module(torch.from_numpy(image), torch.from_numpy(boxes), torch.from_numpy(scores))
        got = session.run(None, {"image": image, "det_boxes": boxes, "det_scores": scores})
        worst = max(worst, _check_outputs(onnx_path, session, ref, got, batch, atol))
    return {"batch_sizes": list(batch_sizes), "max_rel_diff": worst, "atol": atol}


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of paired xyxy boxes (..., 4) → (...)."""
    lo, hi = np.maximum(a[..., :2], b[..., :2]), np.minimum(a[..., 2:], b[..., 2:])
    inter = np.prod(np.clip(hi - lo, 0, None), -1)
    area = lambda x: np.prod(np.clip(x[..., 2:] - x[..., :2], 0, None), -1)  # noqa: E731
    return inter / np.maximum(area(a) + area(b) - inter, 1e-12)


def row_cosine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cosine of paired rows of a, b (..., D) → (...)."""
    return (a * b).sum(-1) / np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-12)


def detection_agreement(ref: tuple, got: tuple) -> dict:
    """How far detector outputs ``got`` are from the reference ``ref``, each (det_features (B, N, 256),
    det_boxes (B, N, 4), det_scores (B, N)), as the policy sees them: a category is detected where its
    score is > 0 (the detector zeroes those below its threshold). Returns the fraction of (image,
    category) detected / not-detected decisions that agree, the mean box IoU and mean feature cosine
    over categories both detect (None where none is), their count, and the max |score difference|."""
    rf, rb, rs = (np.asarray(x, np.float64) for x in ref)
    gf, gb, gs = (np.asarray(x, np.float64) for x in got)
    rdet, gdet = rs > 0, gs > 0  # (B, N)
    both = rdet & gdet
    cos = row_cosine(rf, gf)  # (B, N)
    return {"decisions": int(rdet.size), "decisions_agree": float((rdet == gdet).mean()),
            "detected_ref": int(rdet.sum()), "detected_both": int(both.sum()),
            "mean_box_iou": float(box_iou(rb, gb)[both].mean()) if both.any() else None,
            "mean_feature_cosine": float(cos[both].mean()) if both.any() else None,
            "max_abs_score_diff": float(np.abs(rs - gs).max())}


@torch.no_grad()
def verify_detector_agreement(module: torch.nn.Module, onnx_path: str, image_shape: tuple[int, int],
                              batch_sizes=(1, 2), rounds: int = 4, min_agreement: float = 0.9,
                              min_cosine: float = 0.9, seed: int = 0, images: list[np.ndarray] | None = None) -> dict:
    """An inexact (int8) detector against the float32 PyTorch one on ``rounds`` random uint8 images
    per batch size, or on ``images`` ((1, H, W, 3) each: every one at batch 1, then in pairs):
    ``detection_agreement`` over all of them; ParityError when the decisions agree on less than
    ``min_agreement``, the mean feature cosine is below ``min_cosine``, a shape differs or an output is
    not finite."""
    session = make_session(onnx_path)
    rng = np.random.default_rng(seed)
    if images is None:
        batches = [rng.integers(0, 256, (b, *image_shape, 3), dtype=np.uint8) for b in batch_sizes for _ in range(rounds)]
    else:
        batches = [np.concatenate(part) for part in _singles_then_pairs(images)]
    refs, gots = [], []
    for image in batches:  # (B, H, W, 3)
        ref = [r.numpy() for r in module(torch.from_numpy(image))]
        got = session.run(None, {session.get_inputs()[0].name: image})
        _check_outputs(onnx_path, session, ref, got, len(image), atol=None)  # shapes and finite only
        refs.append(ref)
        gots.append(got)
    cat = lambda xs, i: np.concatenate([x[i] for x in xs])  # noqa: E731
    a = detection_agreement(tuple(cat(refs, i) for i in range(3)), tuple(cat(gots, i) for i in range(3)))
    cosine = a["mean_feature_cosine"]
    if not (a["decisions_agree"] >= min_agreement and (cosine is None or cosine >= min_cosine)):
        raise ParityError(f"{onnx_path}: int8 detector vs float32 PyTorch: detected/not-detected decisions agree on "
                          f"{a['decisions_agree']:.1%} (need {min_agreement:.0%}), mean feature cosine {cosine} "
                          f"(need {min_cosine})")
    return {"batch_sizes": sorted({len(b) for b in batches}), "images": sum(len(r[2]) for r in refs), **a,
            "min_agreement": min_agreement, "min_cosine": min_cosine,
            "image_source": "random" if images is None else "held-out calibration frames"}


def _singles_then_pairs(items: list) -> list[list]:
    """Every item alone (batch 1), then consecutive pairs (batch 2): a dynamic batch dim really is dynamic."""
    return [items[i:i + 1] for i in range(len(items))] + [items[i:i + 2] for i in range(0, len(items) - 1, 2)]


@torch.no_grad()
def verify_resnet_int8(module: torch.nn.Module, onnx_path: str, frames: list[dict], min_cosine: float = 0.95) -> dict:
    """An int8 ResNet (``quantize_resnet``) against the float32 PyTorch module on held-out ``frames``
    (the model's inputs, batch 1 each), run at batch 1 and in pairs (batch 2). The feature map's cosine
    per frame (flattened) and, for the ROI model, the det_features' cosine per detected category;
    ParityError when a mean cosine is below ``min_cosine``, a shape differs or an output is not finite."""
    session = make_session(onnx_path)
    names = [i.name for i in session.get_inputs()]
    refs, gots = [], []  # the batch-1 outputs: [feature_map (1, 512, 7, 7)(, det_features (1, N, 256))] each
    for items in _singles_then_pairs(frames):
        feed = {n: np.concatenate([f[n] for f in items]) for n in names}
        ref = module(*[torch.from_numpy(feed[n]) for n in names])
        ref = [r.numpy() for r in (ref if isinstance(ref, tuple) else (ref,))]
        got = session.run(None, feed)
        _check_outputs(onnx_path, session, ref, got, len(items), atol=None)  # shapes and finite only
        if len(items) == 1:
            refs.append(ref)
            gots.append(got)
    ref_map, got_map = (np.concatenate([x[0] for x in xs]).reshape(len(frames), -1).astype(np.float64) for xs in (refs, gots))
    cos = row_cosine(ref_map, got_map)
    out = {"batch_sizes": [1, 2], "frames": len(frames), "feature_map_mean_cosine": float(cos.mean()),
           "feature_map_min_cosine": float(cos.min()),
           "feature_map_rel_error": float(np.linalg.norm(got_map - ref_map) / max(np.linalg.norm(ref_map), 1e-12)),
           "min_cosine": min_cosine}
    failed = out["feature_map_mean_cosine"] < min_cosine
    if "det_scores" in names:  # the ROI model: det_features of the detected categories
        rf, gf = (np.concatenate([x[1] for x in xs]).astype(np.float64) for xs in (refs, gots))
        detected = np.concatenate([f["det_scores"] for f in frames]) > 0  # (frames, N)
        det_cos = row_cosine(rf, gf)[detected]
        out["det_features_detected"] = int(detected.sum())
        out["det_features_mean_cosine"] = float(det_cos.mean()) if det_cos.size else None
        failed |= bool(det_cos.size) and out["det_features_mean_cosine"] < min_cosine
    if failed:
        raise ParityError(f"{onnx_path}: int8 ResNet-18 vs float32 PyTorch on {len(frames)} frames: mean feature-map "
                          f"cosine {out['feature_map_mean_cosine']:.4f}, det_features "
                          f"{out.get('det_features_mean_cosine')} (need {min_cosine} each)")
    return out
