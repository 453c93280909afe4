"""Tiny random vocabulary (N = 6, k = 12) and observation makers for the model tests (imported by
conftest.py and the test files; pytest puts this folder on sys.path)."""

import torch

N, K = 6, 12


def random_vocabulary():
    g = torch.Generator().manual_seed(0)
    e = torch.randn(N, K, generator=g)
    a = torch.rand(N, N, generator=g)
    a = (a + a.t()) / 2
    a.fill_diagonal_(1.0)
    return e, a


def make_obs(lead: tuple[int, ...], seed: int = 0, p_observed: float = 0.6) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    seen = (torch.rand(*lead, N, 1, generator=g) < p_observed).float()
    return {
        "resnet": torch.randn(*lead, 512, 7, 7, generator=g).relu(),
        "det_features": torch.randn(*lead, N, 256, generator=g) * seen,
        "det_boxes": torch.rand(*lead, N, 4, generator=g) * seen,
        "det_scores": torch.rand(*lead, N, generator=g) * seen.squeeze(-1),
        "target": torch.randint(0, N, lead, generator=g),
    }
