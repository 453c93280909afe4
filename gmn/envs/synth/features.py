"""Perception for the offline format: ResNet-18 feature maps and detector appearance features.

``Perception.forward`` maps RGB frames to the torchvision ResNet-18 trunk's conv5 output V
(512x7x7 on the 224x224-resized, ImageNet-normalised frame, docs/data_format.md) and its conv4 map.
``roi_features`` gives each detection a 256-d appearance feature taken from the *image*: ROI-Align
of conv4 (2x2 cells) and conv5 (mean) inside the box, projected 1536 -> 256 by a fixed seeded
Gaussian matrix (a stand-in for DETR's decoder embedding; it depends on what the box shows).

Weights: ImageNet when ``resnet18-f37072fd.pth`` is in the local torch hub cache (never
downloaded), else a seeded random init (``random-seed-<s>``); the tag goes into metadata.json so
the exporter and the robot can rebuild the same backbone with :func:`build_resnet18`.
"""

from __future__ import annotations

import os
import warnings

import torch
import torch.nn.functional as F
import torchvision
from torch import nn
from torchvision.ops import roi_align

IMAGENET_FILE = "resnet18-f37072fd.pth"
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
ROI_DIM = 256


def build_resnet18(seed: int = 0) -> tuple[nn.Module, str]:
    """ResNet-18 with ImageNet weights from the local hub cache if present, else seeded random."""
    with torch.random.fork_rng(devices=[]):  # seeded init without touching the global RNG
        torch.manual_seed(seed)
        model = torchvision.models.resnet18(weights=None)
    path = os.path.join(torch.hub.get_dir(), "checkpoints", IMAGENET_FILE)
    if os.path.isfile(path):
        model.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        return model.eval(), "imagenet"
    return model.eval(), f"random-seed-{seed}"


class Perception(nn.Module):
    """ResNet-18 trunk (conv1..layer4) + fixed ROI projection."""

    def __init__(self, seed: int = 0):
        super().__init__()
        self.seed = int(seed)  # seeds the random backbone (when no ImageNet weights) and the ROI projection
        net, self.weights_tag = build_resnet18(seed)
        self.stem = nn.Sequential(net.conv1, net.bn1, net.relu, net.maxpool, net.layer1, net.layer2, net.layer3)
        self.layer4 = net.layer4
        g = torch.Generator().manual_seed(seed + 7919)
        self.register_buffer("projection", torch.randn(256 * 4 + 512, ROI_DIM, generator=g) / (256 * 4 + 512) ** 0.5)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1))

        self._ort = None  # an onnxruntime session of trunk(), set by use_onnxruntime()

    def trunk(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x (B, 3, 224, 224) normalised -> (conv5 (B, 512, 7, 7), conv4 (B, 256, 14, 14))."""
        c4 = self.stem(x)
        return self.layer4(c4), c4

    def use_onnxruntime(self, threads: int) -> "Perception":
        """Run ``trunk`` through onnxruntime from now on (fp32, same weights; CPU only): on a CPU
        without native bf16 it is faster than eager fp32 (docs/benchmark.md, *Features*)."""
        import io

        import onnxruntime as ort

        class _Trunk(nn.Module):
            def __init__(self, p: "Perception") -> None:
                super().__init__()
                self.p = p

            def forward(self, x):
                return self.p.trunk(x)

        buf = io.BytesIO()
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
            torch.onnx.export(_Trunk(self).eval(), (torch.zeros(1, 3, 224, 224),), buf, input_names=["x"],
                              output_names=["c5", "c4"], dynamic_axes={"x": {0: "B"}, "c5": {0: "B"}, "c4": {0: "B"}},
                              opset_version=17, dynamo=False)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = max(1, int(threads))
        # No busy-waiting between calls: rendering runs between batches and needs the cores.
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self._ort = ort.InferenceSession(buf.getvalue(), opts, providers=["CPUExecutionProvider"])
        return self

    @property
    def runtime(self) -> str:
        return "onnxruntime" if self._ort is not None else "torch"

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """images (B, H, W, 3) uint8 -> (conv5 (B, 512, 7, 7), conv4 (B, 256, 14, 14)), float32."""
        if images.dim() != 4 or images.shape[-1] != 3:
            raise ValueError(f"images must be (B, H, W, 3) uint8, got {tuple(images.shape)}")
        x = images.permute(0, 3, 1, 2).float() / 255.0  # (B, 3, H, W)
        x = F.interpolate(x, size=(224, 224), mode="bilinear", align_corners=False, antialias=True)
        x = (x - self.mean) / self.std
        if self._ort is not None:
            c5, c4 = self._ort.run(None, {"x": x.contiguous().numpy()})
            return torch.from_numpy(c5), torch.from_numpy(c4)
        c5, c4 = self.trunk(x.contiguous(memory_format=torch.channels_last))
        return c5.float().contiguous(), c4.float().contiguous()

    def roi_features(self, c5: torch.Tensor, c4: torch.Tensor, boxes: torch.Tensor, image_size: int) -> torch.Tensor:
        """boxes (R, 5) = (batch index, x1, y1, x2, y2) in image pixels -> (R, 256) float32."""
        if boxes.numel() == 0:
            return torch.zeros(0, ROI_DIM)
        b4 = roi_align(c4, boxes, output_size=2, spatial_scale=c4.shape[-1] / image_size, sampling_ratio=2, aligned=True)
        b5 = roi_align(c5, boxes, output_size=1, spatial_scale=c5.shape[-1] / image_size, sampling_ratio=2, aligned=True)
        feats = torch.cat([b4.flatten(1), b5.flatten(1)], dim=1)  # (R, 1536)
        return feats @ self.projection


RUNTIMES = ("auto", "torch", "onnxruntime")
"""What runs the ResNet trunk in generation (``synth(runtime=...)``)."""


def check_runtime(runtime: str) -> None:
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {list(RUNTIMES)}, got {runtime!r}")


def resolve_runtime(runtime: str, device: torch.device, autocast_dtype: torch.dtype | None) -> str:
    """``auto``: onnxruntime for fp32 on the CPU (faster there, docs/benchmark.md), else torch
    (bf16 autocast and CUDA stay in torch)."""
    check_runtime(runtime)
    if runtime == "onnxruntime" and (device.type != "cpu" or autocast_dtype is not None):
        raise ValueError(f"runtime='onnxruntime' runs fp32 on the CPU only (device {device.type}, "
                         f"precision {'bf16' if autocast_dtype is not None else 'fp32'}): use precision='fp32', device='cpu'")
    if runtime == "auto":
        return "onnxruntime" if device.type == "cpu" and autocast_dtype is None else "torch"
    return runtime


def resolve_precision(precision: str, device: torch.device) -> torch.dtype | None:
    """``auto``: bf16 autocast where the hardware runs it natively (CPU AMX/AVX512-BF16, CUDA),
    which is much faster than fp32 for ResNet-18 (timings: docs/benchmark.md, *Renderer, detector,
    features*); else fp32."""
    if precision not in ("auto", "fp32", "bf16"):
        raise ValueError(f"precision must be 'auto', 'fp32' or 'bf16', got {precision!r}")
    if precision == "fp32":
        return None
    if precision == "bf16":
        return torch.bfloat16
    if device.type == "cuda":
        return torch.bfloat16
    try:
        return torch.bfloat16 if torch.ops.mkldnn._is_mkldnn_bf16_supported() else None
    except (AttributeError, RuntimeError):
        return None
