"""SSIM against scikit-image, the multi-scale loss against a direct evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from skimage.metrics import structural_similarity

from nlos_learn.losses import MultiScaleLoss, fitting_sigma, ssim


def sk_ssim(a, b, data_range, sigma=1.5):
    return structural_similarity(
        a, b, gaussian_weights=True, sigma=sigma, use_sample_covariance=False, data_range=data_range
    )


@pytest.mark.parametrize("shape", [(32, 32), (11, 11), (24, 40), (17, 13)])
@pytest.mark.parametrize("data_range", [1.0, 255.0])
def test_ssim_matches_scikit_image(rng, shape, data_range):
    a = rng.random((3, *shape)) * data_range
    b = np.clip(a + 0.15 * data_range * rng.standard_normal(a.shape), 0, data_range)
    want = np.array([sk_ssim(a[i], b[i], data_range) for i in range(3)])
    for dtype in (torch.float64, torch.float32):
        got = ssim(
            torch.tensor(a, dtype=dtype)[:, None], torch.tensor(b, dtype=dtype)[:, None], data_range
        )
        np.testing.assert_allclose(got.double().numpy(), want, rtol=0, atol=1e-5)
    assert want.min() < 0.95  # the images differ: the comparison is not trivially 1 = 1


def test_ssim_small_images_window_shrinks_or_raises(rng):
    a, b = rng.random((8, 8)), rng.random((8, 8))
    ta, tb = torch.tensor(a)[None, None], torch.tensor(b)[None, None]
    with pytest.raises(ValueError, match="SSIM window 11 px"):
        ssim(ta, tb, 1.0)
    sig = fitting_sigma(1.5, 8)
    assert sig == pytest.approx(3 / 3.5) and fitting_sigma(1.5, 11) == 1.5
    assert ssim(ta, tb, 1.0, sig).item() == pytest.approx(sk_ssim(a, b, 1.0, sig), abs=1e-10)
    with pytest.raises(ValueError, match="too small"):
        fitting_sigma(1.5, 2)
    with pytest.raises(ValueError, match="data_range"):
        ssim(ta, tb, 0.0, sig)


def test_multiscale_loss_is_the_weighted_sum(rng):
    sizes = [(8, 8), (16, 16), (32, 32)]
    preds = [torch.tensor(rng.random((2, 1, *s)), requires_grad=True) for s in sizes]
    targets = [torch.tensor((rng.random((2, 1, *s)) > 0.5).astype(float)) for s in sizes]
    gamma, beta, alpha = (0.6, 0.8, 1.0), (0.6, 0.8, 1.0), 0.05
    got = MultiScaleLoss(gamma, beta, alpha)(preds, targets)
    want = 0.0
    for p, t, g, b in zip(preds, targets, gamma, beta, strict=True):
        p, t = p.detach().numpy(), t.numpy()
        sig = fitting_sigma(1.5, p.shape[-1])
        s = np.mean([sk_ssim(p[i, 0], t[i, 0], 1.0, sig) for i in range(2)])
        want += g * np.mean((p - t) ** 2) + alpha * b * (1 - s)
    assert got.item() == pytest.approx(want, rel=1e-9)
    got.backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in preds)
    mse_only = MultiScaleLoss(gamma, (0, 0, 0), 0.0)(preds, targets).item()
    direct = sum(
        g * float(((p.detach() - t) ** 2).mean())
        for p, t, g in zip(preds, targets, gamma, strict=True)
    )
    assert mse_only == pytest.approx(direct, rel=1e-12)
    assert mse_only < got.item()  # the SSIM term adds something
