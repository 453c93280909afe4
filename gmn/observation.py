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

RESNET_SHAPE = (512, 7, 7)
DET_FEATURE_DIM = 256

ACTIONS = ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown", "Done")
DONE = ACTIONS.index("Done")  # 5


def observation_space(num_categories: int):
    """The gymnasium ``spaces.Dict`` of one observation (shared by every environment adapter)."""
    from gymnasium import spaces

    n = num_categories
    return spaces.Dict(
        {
            "resnet": spaces.Box(-np.inf, np.inf, RESNET_SHAPE, np.float32),
            "det_features": spaces.Box(-np.inf, np.inf, (n, DET_FEATURE_DIM), np.float32),
            "det_boxes": spaces.Box(0.0, 1.0, (n, 4), np.float32),
            "det_scores": spaces.Box(0.0, 1.0, (n,), np.float32),
            "target": spaces.Discrete(n),
        }
    )


def observation_spec(num_categories: int) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Name -> (shape, dtype) of one unbatched observation."""
    n = num_categories
    return {
        "resnet": (RESNET_SHAPE, np.dtype(np.float32)),
        "det_features": ((n, DET_FEATURE_DIM), np.dtype(np.float32)),
        "det_boxes": ((n, 4), np.dtype(np.float32)),
        "det_scores": ((n,), np.dtype(np.float32)),
        "target": ((), np.dtype(np.int64)),
    }
