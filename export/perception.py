"""Perception models in exportable form: image → the policy's observation inputs (docs/export.md).

``ResNetFeatures``: uint8 RGB image (B, 224, 224, 3) → V (B, 512, 7, 7), the ResNet-18 trunk with
the ImageNet normalisation *inside* the graph, so the robot only resizes (the sidecar says how).
Its weights are ``gmn.envs.synth.features.build_resnet18``'s — the backbone the benchmark's
feature maps were computed with — or a local torchvision state dict.

``DetrPerNode``: uint8 RGB image (B, H, W, 3) → per-category ``det_features`` (B, N, 256),
``det_boxes`` (B, N, 4) xyxy in [0, 1] and ``det_scores`` (B, N), from a transformers
``DetrForObjectDetection``: DETR's post-processing (softmax, no-object dropped, each query's best
class), then a label map from the detector's classes to the vocabulary, then the highest-
confidence query per category (as the offline data's detections: docs/data_format.md); categories
below ``score_threshold`` are all zeros, the policy's "not detected". The feature is the query's
decoder output (256-d, as in the field's DETR features).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Optional, Sequence

import torch
from torch import Tensor, nn

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
RESNET_INPUT = (224, 224)

# Vocabulary category -> COCO class name (DETR's COCO id2label). Categories absent from COCO
# (CoffeeMachine, Pan, LightSwitch, ...) have no entry: a COCO detector never reports them.
COCO_NAMES = {
    "AlarmClock": "clock", "Book": "book", "Bowl": "bowl", "CellPhone": "cell phone", "Chair": "chair",
    "Fridge": "refrigerator", "Laptop": "laptop", "Microwave": "microwave", "RemoteControl": "remote",
    "Sink": "sink", "Television": "tv", "Toaster": "toaster", "Sofa": "couch", "Bed": "bed",
    "Toilet": "toilet", "Oven": "oven", "Vase": "vase", "Cup": "cup", "Mug": "cup", "Bottle": "bottle",
    "DiningTable": "dining table", "Knife": "knife", "Spoon": "spoon", "Fork": "fork", "Apple": "apple",
    "Plant": "potted plant", "HousePlant": "potted plant", "TeddyBear": "teddy bear", "Scissors": "scissors",
}


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


class ResNetFeatures(nn.Module):
    """uint8 (B, 224, 224, 3) RGB → ResNet-18 conv5 (B, 512, 7, 7), normalisation inside."""

    def __init__(self, weights: Optional[str] = None, seed: int = 0) -> None:
        super().__init__()
        from gmn.envs.synth.features import build_resnet18

        net, self.weights_tag = build_resnet18(seed)
        if weights is not None:
            path = Path(weights)
            if not path.is_file():
                raise ValueError(f"resnet_weights={weights!r}: not a file (a torchvision resnet18 state dict .pth)")
            net.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
            self.weights_tag = f"file:{path.name}"
        self.trunk = nn.Sequential(net.conv1, net.bn1, net.relu, net.maxpool, net.layer1, net.layer2, net.layer3, net.layer4)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1) * 255.0)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1) * 255.0)
        self.eval()

    def forward(self, image: Tensor) -> Tensor:
        x = image.permute(0, 3, 1, 2).float()  # (B, 3, 224, 224), 0..255
        return self.trunk((x - self.mean) / self.std)  # (B, 512, 7, 7)


class ResNetRoiFeatures(nn.Module):
    """The built-in benchmark's perception for given boxes: uint8 (B, 224, 224, 3) RGB, det_boxes
    (B, N, 4) xyxy in [0, 1], det_scores (B, N) → (conv5 (B, 512, 7, 7), det_features (B, N, 256)).

    The same backbone and ROI head the generator wrote the data with (``gmn.envs.synth.features.
    Perception``: ROI-Align of conv4 (2×2) and conv5 (mean) in the box, fixed seeded projection), so a
    policy trained on benchmark data sees its own feature space on the robot; the boxes come from
    the exported detector. Categories with score 0 (not detected) get zero features, as in the data.
    """

    def __init__(self, seed: int = 0) -> None:
        super().__init__()
        from gmn.envs.synth.features import Perception

        self.perception = Perception(seed)  # the generator's own trunk, ROI head and projection
        self.weights_tag, self.seed = self.perception.weights_tag, self.perception.seed
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1) * 255.0)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1) * 255.0)
        self.eval()

    def forward(self, image: Tensor, det_boxes: Tensor, det_scores: Tensor) -> tuple[Tensor, Tensor]:
        x = image.permute(0, 3, 1, 2).float()  # (B, 3, 224, 224), 0..255; the robot resized it
        c4 = self.perception.stem((x - self.mean) / self.std)  # (B, 256, 14, 14)
        c5 = self.perception.layer4(c4)  # (B, 512, 7, 7)
        b, n = det_boxes.shape[0], det_boxes.shape[1]
        index = torch.arange(b, dtype=det_boxes.dtype).repeat_interleave(n).unsqueeze(-1)  # (B·N, 1)
        side = float(RESNET_INPUT[0])
        rois = torch.cat([index, det_boxes.reshape(b * n, 4) * side], -1)  # (B·N, 5), boxes in 224² pixels
        feats = self.perception.roi_features(c5, c4, rois, side)  # (B·N, 256), as the generator computes them
        keep = (det_scores > 0).to(feats.dtype).reshape(b * n, 1)
        return c5, (feats * keep).reshape(b, n, -1)


def build_label_map(id2label: dict, categories: Sequence[str], label_map: str) -> dict[str, int]:
    """Vocabulary category -> detector class id.

    ``label_map``: ``"coco"`` (categories matched to the detector's class names through
    ``COCO_NAMES``, or by name), ``"identity"`` (class k is category k; a detector fine-tuned on the
    vocabulary), or a JSON file ``{category: detector class name or id}``. Unmatched categories
    are left out (never detected).
    """
    ids = {int(k): str(v) for k, v in id2label.items()}
    by_name = {_norm(v): k for k, v in ids.items()}
    out: dict[str, int] = {}
    if label_map == "identity":
        if len(ids) != len(categories):
            raise ValueError(f"label_map='identity': the detector has {len(ids)} classes, the vocabulary "
                             f"{len(categories)}; expected equal (a detector fine-tuned on the vocabulary)")
        return {c: i for i, c in enumerate(categories)}
    if label_map == "coco":
        for c in categories:
            for name in (COCO_NAMES.get(c), c):
                if name is not None and _norm(name) in by_name:
                    out[c] = by_name[_norm(name)]
                    break
        return out
    path = Path(label_map)
    if not path.is_file():
        raise ValueError(f"label_map={label_map!r}: expected 'coco', 'identity' or a JSON file path")
    for c, v in json.loads(path.read_text()).items():
        if c not in categories:
            raise ValueError(f"label_map {path}: {c!r} is not a vocabulary category ({list(categories)})")
        if isinstance(v, int) or (isinstance(v, str) and v.isdigit()):
            if int(v) not in ids:
                raise ValueError(f"label_map {path}: class id {v} not among the detector's {sorted(ids)}")
            out[c] = int(v)
        elif _norm(v) in by_name:
            out[c] = by_name[_norm(v)]
        else:
            raise ValueError(f"label_map {path}: class {v!r} not among the detector's labels")
    return out


class DetrPerNode(nn.Module):
    """uint8 (B, H, W, 3) RGB → (det_features (B, N, 256), det_boxes (B, N, 4), det_scores (B, N))."""

    def __init__(self, detr: nn.Module, categories: Sequence[str], label_map: dict[str, int],
                 score_threshold: float = 0.3) -> None:
        super().__init__()
        self.detr = detr.eval()
        num_classes = int(detr.config.num_labels)
        if int(detr.config.d_model) != 256:
            raise ValueError(f"detector d_model={detr.config.d_model}: expected 256 (the policy's det_features width)")
        # (C, N) one-hot: class c reports category n. Unmapped classes are all-zero rows.
        table = torch.zeros(num_classes, len(categories))
        for n, c in enumerate(categories):
            if c in label_map:
                table[label_map[c], n] = 1.0
        self.register_buffer("class_to_node", table)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1) * 255.0)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1) * 255.0)
        if not 0.0 < score_threshold < 1.0:
            # 0 would "detect" every unmapped category (score 0 >= 0) with an arbitrary query's feature.
            raise ValueError(f"score_threshold={score_threshold}: expected a value in (0, 1)")
        self.score_threshold = float(score_threshold)

    def forward(self, image: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        x = (image.permute(0, 3, 1, 2).float() - self.mean) / self.std  # (B, 3, H, W)
        out = self.detr(pixel_values=x)
        probs = out.logits.softmax(-1)[..., :-1]  # (B, Q, C): the last class is "no object"
        score, cls = probs.max(-1)  # (B, Q): each query's best class (DETR post-processing)
        per_node = score.unsqueeze(-1) * self.class_to_node[cls]  # (B, Q, N)
        best_score, best_q = per_node.max(1)  # (B, N): highest-confidence query per category
        keep = (best_score >= self.score_threshold).to(best_score.dtype)  # (B, N)
        hidden = out.last_hidden_state  # (B, Q, 256)
        idx = best_q.unsqueeze(-1)
        features = torch.gather(hidden, 1, idx.expand(-1, -1, hidden.shape[-1])) * keep.unsqueeze(-1)  # (B, N, 256)
        cx, cy, w, h = out.pred_boxes.unbind(-1)  # (B, Q) each, normalised centre/size
        xyxy = torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], -1).clamp(0.0, 1.0)  # (B, Q, 4)
        boxes = torch.gather(xyxy, 1, idx.expand(-1, -1, 4)) * keep.unsqueeze(-1)  # (B, N, 4)
        return features, boxes, best_score * keep


def load_detr(path: str):
    """A ``DetrForObjectDetection`` from a local folder (``save_pretrained`` layout); never downloads."""
    p = Path(path)
    if not p.is_dir():
        raise ValueError(f"detector={path!r}: expected a local folder with a transformers DETR (config.json + weights)")
    from transformers import DetrForObjectDetection

    return DetrForObjectDetection.from_pretrained(str(p), local_files_only=True).eval()
