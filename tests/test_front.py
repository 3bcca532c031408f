"""The physics front (nlos_learn/models/front.py): its linear-MMSE estimate against the
textbook closed form, its standardisation, and training / reloading a UNet and NLOS-OT that
use it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_train import OT, tiny

from nlos_learn.config import compose
from nlos_learn.models.front import StackFront, fit_items
from nlos_learn.models.registry import fit_fronts
from nlos_learn.train import load_model, train
from nlos_render.config import ConfigError

SIZE, CELLS, IMAGES = (4, 4), (2, 2), 3  # M = 3 x 16 = 48 pixels, J = 4 cells


def toy(n: int, seed: int = 0, noise: float = 0.05):
    """Random A (M, J) >= 0, binary f, x in the paper layout with white noise of sd ``noise``."""
    g = torch.Generator().manual_seed(seed)
    M, J = IMAGES * SIZE[0] * SIZE[1], CELLS[0] * CELLS[1]
    A = torch.rand(M, J, generator=g, dtype=torch.float64)
    f = (torch.rand(n, J, generator=g) < 0.4).double()
    y = f @ A.T + noise * torch.randn(n, M, generator=g, dtype=torch.float64)
    x = torch.zeros(n, 3 * IMAGES, *SIZE)
    x[:, 0::3] = y.view(n, IMAGES, *SIZE).float()
    x[:, 1::3], x[:, 2::3] = 0.5, -0.5  # the coordinate planes
    return A, x, f.view(n, 1, *CELLS).float()


def closed_form(A, mu, C, var, y) -> np.ndarray:
    """mu + C A^T (A C A^T + var I)^-1 (y - A mu): the M x M system, solved directly."""
    S = A @ C @ A.T + var * np.eye(len(A))
    return mu + C @ A.T @ np.linalg.solve(S, y - A @ mu)


def test_estimate_equals_the_closed_form():
    A, x, f = toy(400)
    front = StackFront(3 * IMAGES, SIZE, CELLS, A).fit(x, f)
    F = f.reshape(len(f), -1).double().numpy()
    mu, C = F.mean(0), np.cov(F.T) + 1e-6 * np.eye(F.shape[1])
    An = A.numpy()
    P = np.eye(len(An)) - An @ np.linalg.pinv(An)  # projector onto range(A)'s complement
    got = front.lmmse(x[:5]).numpy()
    for k in range(5):
        y = x[k, 0::3].reshape(-1).double().numpy()
        var = float(y @ P @ y) / (len(An) - An.shape[1])  # this stack's own noise estimate
        np.testing.assert_allclose(got[k], closed_form(An, mu, C, var, y), rtol=1e-6, atol=1e-9)
    # and the estimate is informative: far closer to f than the prior mean is
    err = ((got - F[:5]) ** 2).mean()
    assert err < 0.1 * ((mu - F[:5]) ** 2).mean()


def test_noise_estimate_recovers_the_noise_level():
    A, x, f = toy(200, noise=0.05)
    front = StackFront(3 * IMAGES, SIZE, CELLS, A).fit(x, f)
    y = x[:, 0::3].reshape(len(x), -1).double()
    r = y - (y @ front.U) @ front.U.T
    var = (r * r).sum(1) / (A.shape[0] - A.shape[1])
    assert abs(float(var.mean()) / 0.05**2 - 1) < 0.05  # 200 x 44 residual values: sd ~1.5%


def test_standardises_the_images_and_keeps_the_planes():
    A, x, f = toy(300)
    front = StackFront(3 * IMAGES, SIZE, CELLS, A).fit(x, f)
    out = front(x)
    assert out.shape == (300, 3 * IMAGES + 1, *SIZE)
    z = out[:, 0 : 3 * IMAGES : 3]
    assert float(z.mean(0).abs().max()) < 1e-5 and float((z.std(0) - 1).abs().max()) < 1e-5
    assert torch.equal(out[:, 1 : 3 * IMAGES : 3], x[:, 1::3])
    # the extra channel is the estimate, each cell a 2x2 block
    est = front.lmmse(x).float().view(300, *CELLS)
    torch.testing.assert_close(out[:, -1, ::2, ::2], est)
    only = StackFront(3 * IMAGES, SIZE, CELLS, lmmse=False).fit(x, f)  # front=standardize
    assert torch.equal(only(x), out[:, :-1]) and only.out_channels == 3 * IMAGES
    with pytest.raises(ValueError, match="does not match the front"):
        front(x[:, :-1])
    with pytest.raises(ValueError, match="fit needs >= 2"):
        front.fit(x[:1], f[:1])


@pytest.mark.parametrize("extra", [[], OT], ids=["unet", "nlos_ot"])
def test_trains_and_reloads_with_the_front(tmp_path, extra):
    cfg = tiny(tmp_path, *extra, "model.front=lmmse", "model.front_fit=8", "train.epochs=2")
    result = train(cfg, tmp_path / "run")
    assert result["epochs"] == 2
    model, state = load_model(tmp_path / "run/checkpoints/last.pt")
    fronts = [m for m in model.modules() if isinstance(m, StackFront)]
    assert len(fronts) == 1 and float(fronts[0].y_std.min()) > 0
    assert float(fronts[0].A.abs().sum()) > 0  # the basis travelled in the checkpoint
    from nlos_learn.datasets import split_datasets

    parts, _ = split_datasets(cfg.data)
    x, f = fit_items(parts["train"], 8)
    refit = StackFront(x.shape[1], x.shape[2:], f.shape[2:], fronts[0].A.clone())
    assert fit_fronts(torch.nn.Sequential(refit), x, f) == 1  # same items: same statistics
    for name in ("y_mean", "y_std", "mu"):
        torch.testing.assert_close(getattr(refit, name), getattr(fronts[0], name), msg=name)
    # (L Q is unique only up to rotations within repeated eigenvalues; the estimate is unique)
    torch.testing.assert_close(refit.lmmse(x), fronts[0].lmmse(x), rtol=1e-6, atol=1e-9)
    with torch.no_grad():
        a, b = model.reconstruct(x[:2]), model.reconstruct(x[:2])
    assert torch.equal(a, b) and a.shape == (2, 1, 16, 16)


def test_trains_with_the_standardised_stack_only(tmp_path):
    cfg = tiny(tmp_path, "model.front=standardize", "model.front_fit=8", "train.epochs=1")
    train(cfg, tmp_path / "run")
    model, state = load_model(tmp_path / "run/checkpoints/last.pt")
    (front,) = [m for m in model.modules() if isinstance(m, StackFront)]
    assert not front.lmmse_channel and front.A.numel() == 0 and float(front.y_std.min()) > 0
    assert state["identity"]["in_channels"] == 75  # the data's channels: no extra one


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            ["model.front=wiener"],
            "model.front='wiener': choose one of ['none', 'standardize', 'lmmse']",
        ),
        (["model=subspace_mlp", "model.front=lmmse"], "model.front='lmmse': the SubspaceMLP"),
        (["model.front=lmmse", "model.front_fit=1"], "model.front_fit=1: needs >= 2"),
    ],
)
def test_front_config_errors(overrides, message):
    with pytest.raises(ConfigError) as err:
        compose(overrides)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)
