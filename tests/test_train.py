"""Training: determinism, exact resume, early stopping, data/model mismatch errors, the CLI.
Tiny runs: 25 spots x 16x16 px stacks composed on the fly, a 4-layer UNet 4 -> 8 channels."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from nlos_learn.config import compose
from nlos_learn.datasets import split_datasets
from nlos_learn.losses import MultiScaleLoss, ssim
from nlos_learn.models.registry import build_model
from nlos_learn.models.unet import output_sizes, target_images
from nlos_learn.train import learning_rate, torch_settings, train
from nlos_render.config import ConfigError
from nlos_render.config.schema import REFERENCE_SETTINGS

# three bounces: the training machinery, not the light (a stream with every order, the default:
# test_interreflection.py::test_a_radiosity_corpus_is_the_render_and_equals_the_stream)
GEN = (
    '["corpus=units_small","scene.camera.resolution=[16,16]","corpus.n=20","corpus.split.test=4",'
    '"transport.orders=0"]'
)
TINY = [
    "model=unet_cpu",
    "model.depth=4",
    "model.base=4",
    "model.cap=8",
    "optim=cpu",
    "train.epochs=2",
    "train.tensorboard=false",
    "train.threads=1",
    f"data.generate={GEN}",
]


def tiny(tmp: Path, *extra: str):
    return compose([*TINY, f"data.basis_cache={tmp / 'basis'}", *extra])


def weights(run: Path, name: str = "last.pt") -> dict:
    return torch.load(run / "checkpoints" / name, weights_only=False)["model"]


def same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def strip(history):
    return [{k: v for k, v in e.items() if k != "seconds"} for e in history]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Four tiny runs: two with seed 0 (2 epochs), seed 1, and 1 epoch resumed to 2."""
    tmp = tmp_path_factory.mktemp("train")
    out = {}
    for key, extra in (("a", []), ("b", []), ("seed1", ["seed=1"]), ("r", ["train.epochs=1"])):
        out[key] = train(tiny(tmp, *extra), tmp / key)
    out["resumed"] = train(tiny(tmp), tmp / "r")
    return tmp, out


def test_same_seed_same_weights(runs):
    tmp, out = runs
    assert same(weights(tmp / "a"), weights(tmp / "b"))
    assert strip(out["a"]["history"]) == strip(out["b"]["history"])
    assert not same(weights(tmp / "a"), weights(tmp / "seed1"))


def test_resume_is_exact(runs):
    tmp, out = runs
    assert out["r"]["epochs"] == 1 and out["resumed"]["epochs"] == 2
    assert same(weights(tmp / "a"), weights(tmp / "r"))
    assert strip(out["a"]["history"]) == strip(out["resumed"]["history"])


def test_outputs_and_provenance(runs):
    tmp, out = runs
    run = tmp / "a"
    prov = json.loads((run / "provenance.json").read_text())
    assert prov["seed"] == 0 and prov["config"]["model"]["depth"] == 4
    assert prov["identity"]["in_channels"] == 75 and prov["identity"]["size"] == [16, 16]
    assert prov["data"]["n"] == {"train": 13, "val": 3, "test": 4}
    assert "commit" in prov["git"] and prov["versions"]["torch"]
    hist = json.loads((run / "history.json").read_text())
    assert [e["epoch"] for e in hist] == [0, 1]
    assert [e["lr"] for e in hist] == [1e-3, 1e-3 / (1 + 1 / 3)]
    assert all(-1 <= e["val_ssim"] <= 1 and e["train_loss"] > 0 for e in hist)
    assert hist[1]["train_loss"] < hist[0]["train_loss"]  # it learns
    best = torch.load(run / "checkpoints" / "best.pt", weights_only=False)
    assert best["val_ssim"] == max(e["val_ssim"] for e in hist)
    assert not list(run.glob("**/*.tmp*"))  # atomic writes leave no temporaries


def test_learning_rate_schedule():
    cfg = compose([])
    assert [learning_rate(cfg.optim, e) for e in (0, 3, 6)] == pytest.approx(
        [5e-5, 2.5e-5, 5e-5 / 3]
    )


def test_early_stopping(tmp_path):
    # min_delta 1: no epoch can beat the first by a whole SSIM unit
    result = train(
        tiny(tmp_path, "train.epochs=6", "train.patience=2", "train.min_delta=1.0"),
        tmp_path / "run",
    )
    assert result["stopped_early"] and result["epochs"] == 3
    assert torch.load(tmp_path / "run/checkpoints/best.pt", weights_only=False)["epoch"] == 1


def test_data_model_mismatch_is_one_line(tmp_path):
    cases = [
        (
            ["model.resolution=[32,32]"],
            "model.resolution=[32, 32]: the data's stacks are 16x16 px (stream: ",
        ),
        (["model.spots=9"], "model.spots=9: the data has 25 spots"),
        (["data.spots=3x3", "model.spots=25"], "model.spots=25: the data has 9 spots"),
        (
            ["model.depth=5"],
            "model.depth=5: the data's 16x16 px stacks are not multiples of 2^depth",
        ),
    ]
    for extra, message in cases:
        with pytest.raises(ConfigError) as err:
            train(tiny(tmp_path, *extra), tmp_path / "run")
        assert str(err.value).startswith(message) and "\n" not in str(err.value)
    assert not (tmp_path / "run").exists()


def test_resume_refuses_another_model(tmp_path):
    train(tiny(tmp_path, "train.epochs=1"), tmp_path / "run")
    with pytest.raises(ValueError, match="another model"):
        train(tiny(tmp_path, "model.base=8"), tmp_path / "run")


@pytest.mark.parametrize(
    "override, message",
    [
        ("model.head=relu", "model.head='relu': choose one of ['sigmoid', 'tanh', 'identity']"),
        ("loss.gamma=[1.0,1.0]", "loss.gamma=[1.0, 1.0]: needs 3 weights >= 0"),
        ("optim.lr=0", "optim.lr=0.0: must be > 0"),
        ("data.source=corpus", "data.corpus_dir='': data.source=corpus needs a directory"),
    ],
)
def test_config_errors(override, message):
    with pytest.raises(ConfigError, match=None) as err:
        compose([override])
    assert str(err.value).startswith(message)


OT = [
    "model=nlos_ot_cpu",
    "model.depth=4",
    "model.base=4",
    "model.cap=8",
    "model.latent=8",
    "model.ae_epochs=1",
]


@pytest.fixture(scope="module")
def ot_runs(tmp_path_factory):
    """NLOS-OT, 1 autoencoder epoch + 1 stack-encoder epoch: twice, and 1 epoch (stage 1 only)
    resumed to 2 (across the stage boundary)."""
    tmp = tmp_path_factory.mktemp("train_ot")
    out = {}
    for key, extra in (("a", []), ("b", []), ("r", ["train.epochs=1"])):
        out[key] = train(tiny(tmp, *OT, *extra), tmp / key)
    out["stage1"] = weights(tmp / "r")
    out["resumed"] = train(tiny(tmp, *OT), tmp / "r")
    return tmp, out


def test_nlos_ot_deterministic_and_resume_exact_across_stages(ot_runs):
    tmp, out = ot_runs
    assert same(weights(tmp / "a"), weights(tmp / "b"))
    assert same(weights(tmp / "a"), weights(tmp / "r"))
    assert strip(out["a"]["history"]) == strip(out["resumed"]["history"])
    hist = out["a"]["history"]
    assert [e["stage"] for e in hist] == [1, 2]
    assert [e["lr"] for e in hist] == [1e-3, 1e-3]  # the schedule restarts at stage 2


def test_nlos_ot_stages_train_their_own_parameters(ot_runs):
    """Stage 1 leaves the stack encoder at its initialisation; stage 2 leaves the autoencoder
    (target encoder and decoder) bit for bit as stage 1 left it and moves the stack encoder."""
    tmp, out = ot_runs
    cfg = tiny(tmp, *OT)
    torch.manual_seed(int(cfg.seed))
    init = build_model(cfg.model, 75, (16, 16)).state_dict()
    s1, s2 = out["stage1"], weights(tmp / "a")
    enc = [k for k in s1 if k.startswith("stack_encoder.")]
    ae = [k for k in s1 if k.startswith(("target_encoder.", "decoder."))]
    assert enc and ae and len(enc) + len(ae) == len(s1)
    assert all(torch.equal(s1[k], init[k]) for k in enc)
    assert not all(torch.equal(s1[k], init[k]) for k in ae)  # stage 1 trained the autoencoder
    assert all(torch.equal(s2[k], s1[k]) for k in ae)  # frozen in stage 2
    assert not all(torch.equal(s2[k], s1[k]) for k in enc)


def test_nlos_ot_early_stopping_counts_stage_2_only(tmp_path):
    # 2 autoencoder epochs, then patience 1 with min_delta 1: epoch 2 is the best, epoch 3 not
    result = train(
        tiny(
            tmp_path,
            *OT,
            "model.ae_epochs=2",
            "train.epochs=6",
            "train.patience=1",
            "train.min_delta=1.0",
        ),
        tmp_path / "run",
    )
    assert result["stopped_early"] and result["epochs"] == 4
    assert torch.load(tmp_path / "run/checkpoints/best.pt", weights_only=False)["epoch"] == 3


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["model=nlos_ot_cpu", "model.latent=0"], "model.latent=0: must be > 0"),
        (["model=nlos_ot_cpu", "model.ae_epochs=0"], "model.ae_epochs=0: nlos_ot needs >= 1"),
        (["model.latent_weight=-1"], "model.latent_weight=-1.0: must be >= 0"),
    ],
)
def test_nlos_ot_config_errors(overrides, message):
    with pytest.raises(ConfigError) as err:
        compose(overrides)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_overfits_a_few_samples(tmp_path):
    """The pipeline can learn: 400 Adam steps on 8 stream samples reach a training SSIM far
    above the ~0 of predicting the mean (a swapped x/f pairing or a broken head would not).
    At lr 1e-3 the SSIM dips on its way up (seed 0 on one AMD EPYC: 0.67 at step 200, 0.36 at
    300, 0.93 at 400), so a threshold at step 300 passed or failed with the CPU; at lr 3e-3
    seeds 0-2 read 0.99-1.00 at step 400."""
    torch.manual_seed(0)
    cfg = tiny(tmp_path, "model.base=8", "model.cap=32")
    parts, info = split_datasets(cfg.data)
    x, f = (torch.stack(v) for v in zip(*[parts["train"][i] for i in range(8)], strict=True))
    model = build_model(cfg.model, 75, info.size)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    loss_fn = MultiScaleLoss(cfg.loss.gamma, cfg.loss.beta, cfg.loss.alpha)
    targets = target_images(f, output_sizes(info.size))
    with torch_settings(threads=1):
        for step in range(400):
            preds = model(x)
            loss = loss_fn(preds, targets)
            if step == 0:
                first = (loss.item(), ssim(preds[-1], targets[-1], 1.0).mean().item())
            opt.zero_grad()
            loss.backward()
            opt.step()
        final = ssim(model(x)[-1], targets[-1], 1.0).mean().item()
    assert first[1] < 0.05 and final > 0.5 and loss.item() < 0.5 * first[0]


@pytest.mark.parametrize("orders", [0, -1])
def test_physics_aware_input(tmp_path, orders):
    """data.physics adds A^T y / diag(A^T A), checked against the transport's own A_adjoint
    (three bounces) and, under every wall <-> board order, against the radiosity model's
    cells-alone columns rendered one lit cell at a time (its tangent at f = 0: the exchange
    of each cell with the wall, none between cells), not the three-bounce basis."""
    from nlos_learn.datasets import generate_config
    from nlos_render.transport.analytic import AnalyticTransport

    gen = GEN.replace('"transport.orders=0"', f'"transport.orders={orders}"')
    cfg = tiny(
        tmp_path, "data.physics=true", "data.clean=true", "train.epochs=1", f"data.generate={gen}"
    )
    parts, info = split_datasets(cfg.data)
    x, f = parts["train"][0]
    assert info.channels == 76 and info.spots == 25 and x.shape == (76, 16, 16)
    gcfg = generate_config(cfg.data)
    transport = AnalyticTransport.from_config(gcfg)
    assert transport.orders == orders
    J = transport.shape[-1]
    if orders:  # column j: the model's stack of cell j alone (L, H, W, J), radiance
        basis = torch.stack([transport.render(np.eye(J)[j]) for j in range(J)], -1).double()
    else:
        basis = transport.basis().double()
    peak = float(transport.render(np.ones(J)).abs().max())  # the reference peak: all cells on
    y = x[0:75:3].double() * peak  # radiance
    g = torch.einsum("lhwj,lhw->j", basis, y) / (basis**2).sum((0, 1, 2))
    if not orders:
        adjoint = transport.A_adjoint(y).double() / (basis**2).sum((0, 1, 2))
        torch.testing.assert_close(g, adjoint, rtol=1e-5, atol=0)  # float32 sums
    want = target_images(g.view(1, 1, 8, 8).float(), [(16, 16)])[0][0, 0]
    torch.testing.assert_close(x[75], want, rtol=1e-4, atol=1e-4 * float(want.abs().max()))
    assert not torch.equal(x[75], torch.zeros_like(x[75]))
    if orders:  # the three-bounce basis would give another channel
        three = AnalyticTransport.from_config(gcfg, orders=0).basis().double()
        g3 = torch.einsum("lhwj,lhw->j", three, y) / (three**2).sum((0, 1, 2))
        assert (g3 - g).abs().max() > 1e-3 * g.abs().max()
        return
    result = train(cfg, tmp_path / "run")
    assert result["epochs"] == 1
    ident = torch.load(tmp_path / "run/checkpoints/last.pt", weights_only=False)["identity"]
    assert ident["in_channels"] == 76


def run_cli(tmp: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "nlos_learn.cli.train", f"hydra.run.dir={tmp / 'run'}", *args]
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


def test_cli_trains_and_fails_in_one_line(tmp_path):
    proc = run_cli(tmp_path, *TINY, "train.epochs=1", f"data.basis_cache={tmp_path / 'basis'}")
    assert proc.returncode == 0, proc.stderr
    assert "nlos-train: default: unet_cpu on 25 spots x 16x16 px -> 8x8 cells" in proc.stdout
    assert "epoch 0: lr 0.001" in proc.stdout
    assert (tmp_path / "run/checkpoints/best.pt").is_file()
    assert (tmp_path / "run/provenance.json").is_file() and (tmp_path / "run/.hydra").is_dir()
    bad = run_cli(tmp_path / "bad", "model.head=relu")
    assert bad.returncode == 2 and not (tmp_path / "bad/run").exists()
    assert bad.stderr.strip().splitlines() == [
        "nlos-train: invalid config: model.head='relu': "
        "choose one of ['sigmoid', 'tanh', 'identity']"
    ]


def test_cli_sweep_over_models_and_loss_weights(tmp_path):
    """nlos-train -m model=unet_cpu,subspace_mlp loss.alpha=0,0.2: four runs, each in its own
    directory named by its overrides, each with the model and alpha it was asked for."""
    tiny_models = [o for o in TINY if not o.startswith("model=")]
    cmd = [
        sys.executable,
        "-m",
        "nlos_learn.cli.train",
        "-m",
        f"hydra.sweep.dir={tmp_path / 'multirun'}",
        "model=unet_cpu,subspace_mlp",
        "loss.alpha=0,0.2",
        *tiny_models,
        "model.hidden=16",
        "train.epochs=1",
        f"data.basis_cache={tmp_path / 'basis'}",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    runs = sorted(p.parent for p in (tmp_path / "multirun").rglob("provenance.json"))
    assert len(runs) == 4
    seen = set()
    for run in runs:
        prov = json.loads((run / "provenance.json").read_text())["config"]
        seen.add((prov["model"]["name"], prov["loss"]["alpha"]))
        assert f"loss.alpha={prov['loss']['alpha']:g}" in run.name
        assert (run / "checkpoints" / "best.pt").is_file()
    assert seen == {(m, a) for m in ("unet_cpu", "subspace_mlp") for a in (0.0, 0.2)}


# presets whose runs gave the benchmarks' recorded numbers (REFERENCE_SETTINGS pinned)
RECORDED = ("best_cpu", "best_cpu_paper", "demo", "nlos_ot_cpu", "unet_ss_cpu", "units_cpu")


@pytest.mark.parametrize(
    "preset",
    sorted(p.stem for p in (Path(__file__).parents[1] / "conf" / "experiment").glob("*.yaml")),
)
def test_every_experiment_preset_composes_and_validates(preset, tmp_path):
    """Each README preset is a valid training config (a corpus-fed one given a directory with
    a manifest), and a streamed one's corpus config is a valid nlos-generate config (so the
    stream builds; the fast presets' samplers are named, the recorded ones pin the reference
    settings)."""
    from nlos_learn.datasets import generate_config

    (tmp_path / "manifest.json").write_text("{}")
    cfg = compose([f"experiment={preset}", f"data.corpus_dir={tmp_path}"])  # validates it
    assert cfg.name == preset
    if cfg.data.source == "stream":
        gen = generate_config(cfg.data)  # composes and validates
        if preset.endswith(("_fast", "_stream")):
            assert gen.noise.sampler in ("fast", "vector")
            assert gen.noise.background_capture == "once"
        elif preset in RECORDED:  # the settings their recorded numbers were measured with
            assert set(REFERENCE_SETTINGS) <= set(cfg.data.generate)
            assert gen.noise.sampler == "exact" and gen.corpus.factor_tol is None
        # the light: make demo's preset takes the default (every order), the others the three
        # bounces their numbers were made on
        assert gen.transport.orders == (-1 if preset == "demo" else 0), gen.transport.orders
