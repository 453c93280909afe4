"""The per-step observation contract shared by environments, the policy, export and the edge runtime.

One frame's observation is a dict of arrays (a leading batch dimension is added by vector envs):

==============  =============  ========  ==================================================
key             shape          dtype     meaning
==============  =============  ========  ==================================================
resnet          (512, 7, 7)    float32   ResNet-18 feature map V of the RGB frame
det_features    (N, 256)       float32   F_t: detector appearance feature, best instance per
                                         category, zeros when the category is not detected
det_boxes       (N, 4)         float32   B_t: (x1, y1, x2, y2) normalised to [0, 1]
det_scores      (N,)           float32   s_t: detection confidence, 0 when not detected
target          ()             int64     i*: 0-based index of the target in the vocabulary
==============  =============  ========  ==================================================

N is the vocabulary size. The previous action is not part of the observation: it is recurrent
state (``gmn.models.state``), because the edge runtime must carry it across steps too.
"""

from __future__ import annotations

import numpy as np

RESNET_SHAPE = (512, 7, 7)  # (C, H, W) of the ResNet-18 feature map V
RESNET_CELLS = RESNET_SHAPE[1] * RESNET_SHAPE[2]  # 49: the 7x7 grid the fusion works on
DET_FEATURE_DIM = 256
BOX_DIM = 4  # (x1, y1, x2, y2)

OBS_KEYS = ("resnet", "det_features", "det_boxes", "det_scores", "target")
PERCEPTION_KEYS = OBS_KEYS[:-1]  # what perception computes from a frame; the target comes from the task

ACTIONS = ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown", "Done")
DONE = ACTIONS.index("Done")  # 5


# Where the features of an observation come from (docs/data_format.md, "Feature source"): a policy
# only works on the feature space it was trained on, so data, checkpoint and export sidecar record it.
ROI_FEATURES = "roi-resnet18"  # the built-in benchmark: ROI-Align of the ResNet-18 maps, seeded projection
DETR_FEATURES = "detr-decoder"  # the field's offline data: DETR's decoder output of the box's query


def feature_source(det_features: str, resnet: str, roi_seed: int | None = None) -> dict:
    """``{"det_features", "resnet", "roi_seed"}``: the detection feature kind, the ResNet-18 weights
    tag (``imagenet``, ``random-seed-<s>``, ``file:<name>``) and, for ROI features, the seed of their
    fixed projection (None otherwise)."""
    if det_features not in (ROI_FEATURES, DETR_FEATURES):
        raise ValueError(f"det_features={det_features!r}: expected {ROI_FEATURES!r} or {DETR_FEATURES!r}")
    return {"det_features": det_features, "resnet": str(resnet),
            "roi_seed": int(roi_seed) if det_features == ROI_FEATURES else None}


def backbone_seed(resnet: str) -> int:
    """The seed in a ``random-seed-<s>`` weights tag; 0 for any other tag (ImageNet, a file)."""
    return int(resnet.rsplit("-", 1)[1]) if resnet.startswith("random-seed-") else 0


def observation_spec(num_categories: int) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Name -> (shape, dtype) of one unbatched observation, in ``OBS_KEYS`` order: the one
    definition the envs' spaces, the policy's input check and the export read."""
    n = num_categories
    return {
        "resnet": (RESNET_SHAPE, np.dtype(np.float32)),
        "det_features": ((n, DET_FEATURE_DIM), np.dtype(np.float32)),
        "det_boxes": ((n, BOX_DIM), np.dtype(np.float32)),
        "det_scores": ((n,), np.dtype(np.float32)),
        "target": ((), np.dtype(np.int64)),
    }


def observation_space(num_categories: int):
    """The gymnasium ``spaces.Dict`` of one observation (shared by every environment adapter):
    ``observation_spec`` with boxes and scores bounded to [0, 1] and the target a category index."""
    from gymnasium import spaces

    bounded = {"det_boxes", "det_scores"}  # normalised coordinates, confidences
    space = {}
    for key, (shape, dtype) in observation_spec(num_categories).items():
        if key == "target":
            space[key] = spaces.Discrete(num_categories)
        else:
            low, high = (0.0, 1.0) if key in bounded else (-np.inf, np.inf)
            space[key] = spaces.Box(low, high, shape, dtype.type)
    return spaces.Dict(space)
