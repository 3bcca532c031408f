"""SubspaceMLP: its Wiener features against closed forms, the noise estimate, the contract."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nlos_learn.models.subspace import SubspaceMLP

L, H, W, CELLS = 3, 8, 8, (2, 2)


def _problem(seed=0):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(L * H * W, 4)) * np.array([1.0, 0.5, 0.2, 0.1])
    f = rng.uniform(size=(5, 4))
    return A, f


def _x(y):
    """(B, L H W) images -> (B, 3 L, H, W) paper layout with constant coordinate planes."""
    x = torch.zeros(len(y), 3 * L, H, W, dtype=torch.float32)
    x[:, 0::3] = torch.as_tensor(y, dtype=torch.float32).view(len(y), L, H, W)
    x[:, 1::3], x[:, 2::3] = 0.5, -0.5
    return x


def test_noise_free_wiener_features_are_f():
    A, f = _problem()
    m = SubspaceMLP(3 * L, (H, W), CELLS, basis=A)
    feats = m.features(_x(f @ A.T))
    assert torch.allclose(feats[:, :4], torch.as_tensor(f, dtype=torch.float32), atol=2e-4)
    assert torch.allclose(feats[:, 4:], torch.ones(5, 4), atol=1e-6)  # all reliable


def test_noise_estimate_and_shrinkage():
    """sigma^2 from the residual (chi-square, M - J = 188 dof: 5 sd ~ 50%), and the Wiener
    factors s^2 / (s^2 + sigma^2 / p) computed by hand."""
    A, f = _problem(1)
    sigma, p = 0.3, 0.2
    noise = np.random.default_rng(2).normal(scale=sigma, size=(5, A.shape[0]))
    m = SubspaceMLP(3 * L, (H, W), CELLS, basis=A, prior_var=p)
    t = m.features(_x(f @ A.T + noise))[:, 4:].double().numpy()
    s = np.linalg.svd(A, compute_uv=False)
    want = s**2 / (s**2 + sigma**2 / p)
    assert np.allclose(t, want, rtol=0.1, atol=0.02)
    assert t[:, 0].min() > t[:, -1].max()  # the weak component is shrunk the most


def test_outputs_and_state_round_trip():
    A, f = _problem()
    m = SubspaceMLP(3 * L, (H, W), CELLS, basis=A, hidden=16, layers=2)
    outs = m(_x(f @ A.T))
    assert [tuple(o.shape) for o in outs] == [(5, 1, 2, 2), (5, 1, 4, 4), (5, 1, 8, 8)]
    assert all(((o >= 0) & (o <= 1)).all() for o in outs)
    empty = SubspaceMLP(3 * L, (H, W), CELLS, hidden=16, layers=2)
    empty.load_state_dict(m.state_dict())
    # same weights, same outputs (to float rounding: BLAS may block differently per call)
    assert torch.allclose(empty.reconstruct(_x(f @ A.T)), m.reconstruct(_x(f @ A.T)), atol=1e-6)
    with pytest.raises(ValueError, match="basis"):
        SubspaceMLP(3 * L, (H, W), CELLS, basis=A[:, :3])


def test_trains_loads_and_evaluates_in_the_harness(tmp_path):
    """nlos-train model=subspace_mlp on clean 4x4-cell stacks (cond ~1.6e5, so the Wiener
    features alone nearly give f): the val SSIM rises above the first epoch's, the checkpoint
    reloads to the same reconstructions, nlos-eval's SSIM of best.pt is the training's."""
    from test_eval import GEN4
    from test_train import tiny

    from nlos_learn.config import compose
    from nlos_learn.datasets import split_datasets
    from nlos_learn.evaluate import evaluate
    from nlos_learn.train import load_model, train

    cfg = tiny(
        tmp_path,
        "model=subspace_mlp",
        "model.hidden=64",
        "model.layers=2",
        "train.epochs=30",
        "optim.lr=3e-3",
        "data.clean=true",
        f"data.generate={GEN4}",
    )
    out = train(cfg, tmp_path / "run")
    ssims = [e["val_ssim"] for e in out["history"]]
    assert max(ssims[1:]) > ssims[0] + 0.2
    model, _ = load_model(tmp_path / "run" / "checkpoints" / "last.pt")
    parts, _ = split_datasets(cfg.data)
    x = torch.stack([parts["val"][k][0] for k in range(2)])
    state = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=False)
    again = SubspaceMLP(x.shape[1], (16, 16), (4, 4), hidden=64, layers=2)
    again.load_state_dict(state["model"])
    with torch.no_grad():
        assert torch.allclose(model.reconstruct(x), again.eval().reconstruct(x), atol=1e-6)
        # batch 1 (nlos-eval) and the training's batch give the same outputs to float32
        # rounding (a few ulp of values in [0, 1]); the float32 projection differed by 4.4e-4
        batched = model.reconstruct(x)
        single = torch.cat([model.reconstruct(x[k : k + 1]) for k in range(len(x))])
        assert (batched - single).abs().max() <= 1e-6
    best = torch.load(tmp_path / "run" / "checkpoints" / "best.pt", weights_only=False)
    assert best["epoch"] == int(np.argmax(ssims)) + 1 and best["val_ssim"] == max(ssims)
    # nlos-eval (scikit-image) on the val split reproduces the training's best val SSIM (torch,
    # float64). They differ only by the outputs' float32 rounding across batch sizes (measured
    # <= 1e-7 in SSIM on an AMD and an Intel CPU); 1e-5 is 100x that and 27x below the 2.7e-4
    # the float32 projection gave on Intel.
    s = evaluate(
        compose(
            [f"run_dir={tmp_path / 'run'}", "split=val", "fps_iters=2", "figure=0"],
            config_name="eval",
        )
    )
    assert s["ssim_mean"] == pytest.approx(max(ssims), abs=1e-5) and s["fps"] > 0
