"""nlos-eval: metrics against scikit-image, solvers through the same harness, the CLI."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from skimage.metrics import peak_signal_noise_ratio, structural_similarity
from test_train import tiny

from nlos_learn.config import compose
from nlos_learn.datasets import split_datasets
from nlos_learn.evaluate import evaluate, image_metrics
from nlos_learn.models.unet import target_images
from nlos_learn.train import load_model, train
from nlos_render.config import ConfigError

# 4x4 cells: cond(A) ~ 1.6e5, so float32 clean stacks are invertible (with 8x8 cells at 16x16 px
# cond(A) ~ 2e8 and TSVD of the float32 stack misses cells by up to 0.5, even without noise)
GEN4_LIST = [
    "corpus=units_small",
    "scene.camera.resolution=[16,16]",
    "scene.target.cells=[4,4]",
    "target.max_units=8",
    "corpus.n=20",
    "corpus.split.test=4",
    "transport.orders=0",  # the linear solvers' and the three-bounce lattice's own model
]
GEN4 = "[" + ",".join(f'"{o}"' for o in GEN4_LIST) + "]"
# every stack at SNR 30 dB (a gain per sample): the decoders' tests then do not depend on how
# many cells a target lights, as they do under one exposure per corpus (the default)
PER_STACK_30DB = ["noise.snr_db=30", "noise.background_capture=per_sample"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("eval")
    cfg = tiny(tmp, "train.epochs=1", "data.clean=true", f"data.generate={GEN4}")
    train(cfg, tmp / "run")
    return tmp / "run", cfg


def first_test_prediction(run_dir, cfg):
    """(prediction, target), both (H, W) float64: best.pt's finest head on test sample 0 and
    the upsampled target, computed here independently of nlos-eval."""
    parts, info = split_datasets(cfg.data)
    x, f = parts["test"][0]
    model, _ = load_model(run_dir / "checkpoints" / "best.pt")
    with torch.no_grad():
        pred = model(x[None])[-1][0, 0].double().numpy()
    return pred, target_images(f[None], [info.size])[0][0, 0].double().numpy()


def read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_model_eval_metrics_and_outputs(run):
    run_dir, cfg = run
    s = evaluate(compose([f"run_dir={run_dir}", "fps_iters=3", "warmup=1"], config_name="eval"))
    out = run_dir / "eval" / "test-model"
    rows = read_csv(out / "metrics.csv")
    assert s["n"] == len(rows) == 4
    assert s["ssim_mean"] == pytest.approx(np.mean([float(r["ssim"]) for r in rows]), rel=1e-12)
    # row 0 recomputed independently: the checkpoint's finest head vs the upsampled target
    pred, target = first_test_prediction(run_dir, cfg)
    sigma = 1.5  # 16 px: the 11-px window fits
    want = structural_similarity(
        pred,
        target,
        gaussian_weights=True,
        sigma=sigma,
        use_sample_covariance=False,
        data_range=1.0,
    )
    assert float(rows[0]["ssim"]) == pytest.approx(want, abs=1e-6)
    assert float(rows[0]["psnr"]) == pytest.approx(
        peak_signal_noise_ratio(target, pred, data_range=1.0), abs=1e-4
    )
    summ = json.loads((out / "summary.json").read_text())
    assert summ["fps"] > 0 and summ["fps_setup"]["batch"] == 1 and summ["fps_setup"]["threads"] >= 1
    assert len(summ["checkpoint_sha256"]) == 64 and summ["git"]
    assert (out / "figure.png").stat().st_size > 1000


def test_solver_on_clean_data_recovers_targets(run):
    run_dir, _ = run
    good = evaluate(
        compose(
            [f"run_dir={run_dir}", "method=tsvd", "solver.rtol=1e-7", "fps_iters=2"],
            config_name="eval",
        )
    )
    assert good["ssim_mean"] > 0.99 and good["psnr_mean"] > 40
    # exact recoveries count 60 dB (the MSE floor), and are counted
    rows = read_csv(run_dir / "eval" / "test-tsvd" / "metrics.csv")
    exact = [int(r["exact"]) for r in rows]
    assert good["exact_rate"] == pytest.approx(np.mean(exact)) and good["psnr_mean"] <= 60.0
    mses = [float(r["mse"]) for r in rows]
    assert good["dataset_psnr"] == pytest.approx(-10 * np.log10(max(np.mean(mses), 1e-6)))
    crude = evaluate(
        compose(
            [f"run_dir={run_dir}", "method=tsvd", "solver.rtol=0.1", "fps_iters=2"],
            config_name="eval",
        )
    )
    assert crude["ssim_mean"] < good["ssim_mean"] - 0.1


def test_refine_search_never_scores_below_a_crude_solver(run):
    """refine=search (local search on each stack's posterior) from a crude TSVD's output:
    on these clean 4x4-cell stacks the search lands on the targets (the likelihood's
    minimum), where the crude solver alone is blurred."""
    run_dir, _ = run
    common = [f"run_dir={run_dir}", "method=tsvd", "solver.rtol=0.1", "fps_iters=2", "figure=0"]
    crude = evaluate(compose(common, config_name="eval"))
    refined = evaluate(compose([*common, "refine=search"], config_name="eval"))
    assert refined["out_dir"].endswith("test-tsvd-search") and refined["refine"]
    assert refined["exact_rate"] == 1.0 and refined["ssim_mean"] > crude["ssim_mean"] + 0.1
    with pytest.raises(ConfigError, match="refine='x': choose one of"):
        compose([*common, "refine=x"], config_name="eval")


def test_eval_on_a_materialised_corpus(run):
    """The same samples materialised give the same scores; a corpus of another spot count is
    refused in one line."""
    from nlos_render.corpus.config import compose as compose_corpus
    from nlos_render.corpus.writer import generate

    run_dir, _ = run
    tmp = run_dir.parent
    same_dir, other_dir = tmp / "same" / "corpus", tmp / "other" / "corpus"
    generate(compose_corpus([*GEN4_LIST, f"corpus.basis_cache={tmp / 'basis'}"]), same_dir)
    other = [*GEN4_LIST, "scene.scan.grid=[3,3]", "corpus.n=6", "corpus.split.test=2"]
    generate(compose_corpus([*other, f"corpus.basis_cache={tmp / 'basis'}"]), other_dir)
    common = [f"run_dir={run_dir}", "fps_iters=1", "warmup=0", "figure=0"]
    stream = evaluate(compose([*common, f"out_dir={tmp / 'e1'}"], config_name="eval"))
    on_disk = evaluate(
        compose([*common, f"out_dir={tmp / 'e2'}", f"corpus_dir={same_dir}"], config_name="eval")
    )
    assert read_csv(tmp / "e1/metrics.csv") == read_csv(tmp / "e2/metrics.csv")
    assert on_disk["data"] == str(same_dir) and stream["data"].startswith("stream: ")
    with pytest.raises(ConfigError) as err:
        evaluate(compose([*common, f"corpus_dir={other_dir}"], config_name="eval"))
    assert str(err.value) == f"model.spots=25: the data has 9 spots ({other_dir})"


def test_metric_size_scores_the_upsampled_images(run):
    """metric_size=[64,64]: the same PSNR as on the 16 px grid, SSIM of both images repeated
    4x4 (recomputed here); a size that is not a multiple of the grid is one line."""
    run_dir, cfg = run
    common = [f"run_dir={run_dir}", "fps_iters=1", "warmup=0", "figure=0", "limit=2"]
    grid = evaluate(compose([*common, f"out_dir={run_dir / 'g'}"], config_name="eval"))
    big = evaluate(
        compose([*common, f"out_dir={run_dir / 'b'}", "metric_size=[64,64]"], config_name="eval")
    )
    assert big["metric_size"] == [64, 64] and grid["metric_size"] == [16, 16]
    assert big["psnr_mean"] == pytest.approx(grid["psnr_mean"], rel=1e-9)
    pred, target = first_test_prediction(run_dir, cfg)
    rep = [np.kron(v, np.ones((4, 4))) for v in (pred, target)]
    want = structural_similarity(
        *rep, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0
    )
    assert float(read_csv(run_dir / "b/metrics.csv")[0]["ssim"]) == pytest.approx(want, abs=1e-6)
    with pytest.raises(ConfigError, match=r"metric_size=\[20, 20\]: is not a multiple"):
        evaluate(compose([*common, "metric_size=[20,20]"], config_name="eval"))


def test_image_metrics_perfect_and_errors(run):
    run_dir, _ = run
    img = np.random.default_rng(0).random((16, 16))
    m = image_metrics(img, img)
    assert m["ssim"] == pytest.approx(1.0) and m["psnr"] == float("inf") and m["mse"] == 0
    with pytest.raises(ConfigError, match="method='svd': choose one of"):
        compose([f"run_dir={run_dir}", "method=svd"], config_name="eval")
    with pytest.raises(ConfigError, match="split='dev': choose one of"):
        compose([f"run_dir={run_dir}", "split=dev"], config_name="eval")
    with pytest.raises(ConfigError, match="holds no provenance.json"):
        compose([f"run_dir={run_dir / 'nope'}"], config_name="eval")


def test_eval_cli(run):
    run_dir, _ = run
    cmd = [
        sys.executable,
        "-m",
        "nlos_learn.cli.eval",
        f"run_dir={run_dir}",
        "fps_iters=2",
        "figure=2",
    ]
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    assert (
        "nlos-eval: model on test (4 samples, stream: " in proc.stdout
        and "FPS (batch 1, cpu," in proc.stdout
    )


@pytest.mark.parametrize("method", ["jvc", "fista_tv"])
def test_jvc_and_fista_tv_run_in_the_harness(run, method):
    run_dir, _ = run
    extra = ["solver.iterations=50", "solver.tv_iterations=5", "fps_iters=2", "limit=2"]
    result = evaluate(
        compose([f"run_dir={run_dir}", f"method={method}", *extra], config_name="eval")
    )
    assert -1 <= result["ssim_mean"] <= 1  # registered and run; 50 iterations are not tuned
    with pytest.raises(ConfigError, match="solver.relaxation=2.5: must lie in \\(0, 2\\]"):
        compose([f"run_dir={run_dir}", "solver.relaxation=2.5"], config_name="eval")


@pytest.fixture(scope="module")
def noisy_run(tmp_path_factory):
    """A streamed 4x4-cell run on noisy stacks (SNR 30 dB), one epoch."""
    tmp = tmp_path_factory.mktemp("noisy")
    noisy = [*GEN4_LIST, *PER_STACK_30DB]
    gen = "[" + ",".join(f'"{o}"' for o in noisy) + "]"
    cfg = tiny(tmp, "train.epochs=1", f"data.generate={gen}")
    train(cfg, tmp / "run")
    return tmp / "run", cfg


def test_posterior_method_matches_the_bound_on_the_same_targets(noisy_run, tmp_path):
    """nlos-eval method=posterior on a noisy 4x4-cell streamed run: the same targets and noise
    as nlos-bound's (the test split's first samples); tempering puts R-hat and the
    better-than-truth rate in the summary, the lattice engine its certified rate, and its
    exact MAP is at least as exact as the sampler's best state."""
    from nlos_learn.bayes.bound import test_indices
    from nlos_learn.methods import stream_indices

    run_dir, cfg = noisy_run
    common = [f"run_dir={run_dir}", "method=posterior", "figure=0"]
    small = [
        "posterior.engine=tempering",
        "posterior.sweeps=150",
        "posterior.burn=50",
        "posterior.temperatures=4",
    ]
    s = evaluate(compose([*common, *small, "posterior.block=2"], config_name="eval"))
    assert s["n"] == 4 and s["fps_setup"]["batch"] == 4
    assert {"rhat_max", "better_than_truth_rate", "exact_rate", "dataset_psnr"} <= set(s)
    assert {"mean_ssim", "map_ssim", "sharp_ssim", "sharp_dataset_psnr"} <= set(s)
    m = evaluate(
        compose(
            [*common, *small, "estimate=map", "out_dir=" + str(tmp_path / "m")], config_name="eval"
        )
    )
    assert m["exact_rate"] >= 0.5 and m["ssim_mean"] > 0.8  # SNR 30 dB, 16 cells: easy
    lat = evaluate(
        compose([*common, "estimate=map", f"out_dir={tmp_path / 'l'}"], config_name="eval")
    )
    assert lat["engine"] == "lattice" and lat["certified_rate"] == 1.0
    assert lat["exact_rate"] >= m["exact_rate"] and "rhat_max" not in lat
    parts, _ = split_datasets(cfg.data)
    stream, idx = stream_indices(parts["test"])
    assert list(idx) == list(test_indices(stream.cfg, 4))
    with pytest.raises(ConfigError, match="posterior.burn=150: must be <"):
        compose([*common, "posterior.sweeps=150", "posterior.burn=150"], config_name="eval")


def test_lattice_decoder_recovers_targets_beyond_the_training_prior(noisy_run, tmp_path):
    """method=lattice decodes each stack alone (its own noise scale, no truth, no recorded
    gain): on the noisy 4x4-cell test split it recovers every target, certified. Hand-made
    targets with 12 and 16 lit cells (the training prior allows <= 8): with posterior.counts=
    prior the MAP cannot have them (at most 8 lit), with counts=any both come back exactly."""
    run_dir, _ = noisy_run
    common = [f"run_dir={run_dir}", "method=lattice", "figure=0", "fps_iters=2"]
    s = evaluate(compose(common, config_name="eval"))
    assert s["exact_rate"] == 1.0 and s["certified_rate"] == 1.0 and s["n"] == 4
    assert s["psnr_mean"] == 60.0 and s["decodes_per_second"] > 0
    hand = {
        "twelve": [[1, 1, 1, 1], [1, 0, 0, 1], [1, 0, 0, 1], [1, 1, 1, 1]],
        "full": [[1] * 4] * 4,
    }
    path = tmp_path / "t.json"
    path.write_text(json.dumps(hand))
    for counts, want in (("prior", 0.0), ("any", 1.0)):
        out = [
            *common,
            f"targets={path}",
            f"posterior.counts={counts}",
            f"out_dir={tmp_path / counts}",
        ]
        r = evaluate(compose(out, config_name="eval"))
        assert r["exact_rate"] == want, counts
    with pytest.raises(ConfigError, match="posterior.counts='some': choose one of"):
        compose([*common, "posterior.counts=some"], config_name="eval")


def test_lattice_decoder_mean_is_its_posterior_mean(noisy_run, tmp_path):
    """estimate=mean: the decoder returns the exp(-dU)-weighted mean of its states within
    posterior.spread nats, which on a 4x4-cell stack (noise raised so that many states
    compete) equals the mean over all 2^16 states of its own posterior within that spread."""
    import itertools

    from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch
    from nlos_learn.methods import stack_of

    run_dir, cfg = noisy_run
    parts, info = split_datasets(cfg.data)
    like = LikelihoodSearch(info.corpus_config, "all", cfg.data.basis_cache)
    decoder = LatticeDecoder(like, estimate="mean", spread=12.0, max_states=70_000)
    x, _ = parts["test"][0]
    y = stack_of(x[None], x.shape[0] // 3)
    y = y + np.random.default_rng(0).normal(scale=0.3 * y.std(), size=y.shape)
    got = decoder(y)
    post = like.posterior(y)
    G, h = post.G[0].numpy(), post.h[0].numpy()
    F = np.array(list(itertools.product([0.0, 1.0], repeat=16)))
    lp = like.prior.count_table()[F.sum(1).astype(int)]
    ok = np.isfinite(lp)
    F, lp = F[ok], lp[ok]
    U = 0.5 * np.einsum("si,ij,sj->s", F, G, F) - F @ h - lp
    near = U <= U.min() + 12.0
    w = np.exp(-(U[near] - U.min()))
    assert near.sum() > 3 and decoder.last.complete  # a real spread, exactly listed
    np.testing.assert_allclose(got, like.prior.value * (w @ F[near]) / w.sum(), atol=1e-8)
    assert np.array_equal(decoder.last.map, F[np.argmin(U)])
    s = evaluate(
        compose(
            [f"run_dir={run_dir}", "method=lattice", "estimate=mean", "figure=0", "fps_iters=2"],
            config_name="eval",
        )
    )
    assert s["estimate"] == "mean" and s["lattice"]["spread"] == 12.0 and s["n"] == 4
    # estimate=sharp: the same mean, the cells lit with probability < threshold dark
    p_lit = (w @ F[near]) / w.sum()
    for threshold in (0.5, 0.2):
        dimmed = (p_lit > 1e-6) & (p_lit < threshold)
        sharp = LatticeDecoder(
            like, estimate="sharp", spread=12.0, max_states=70_000, threshold=threshold
        )(y)
        want = like.prior.value * np.where(p_lit >= threshold, p_lit, 0.0)
        np.testing.assert_allclose(sharp, want, atol=1e-8)
        if threshold == 0.5:  # the test is not vacuous: some cells dimmed, some kept
            assert dimmed.any() and ((p_lit >= 0.5) & (p_lit < 1 - 1e-6)).any()
    s = evaluate(
        compose(
            [
                f"run_dir={run_dir}",
                "method=lattice",
                "estimate=sharp",
                "sharp_threshold=0.3",
                "figure=0",
                "fps_iters=2",
                f"out_dir={tmp_path / 'sharp'}",
            ],
            config_name="eval",
        )
    )
    assert s["estimate"] == "sharp" and s["sharp_threshold"] == 0.3
    with pytest.raises(ValueError, match="estimate='median'"):
        LatticeDecoder(like, estimate="median")
    with pytest.raises(ConfigError, match="sharp_threshold=1.5: must lie in"):
        compose([f"run_dir={run_dir}", "sharp_threshold=1.5"], config_name="eval")


def test_geometry_search_finds_the_board_distance(noisy_run, tmp_path):
    """geometry.candidates: stacks of a board 3 cm further than the run's are decoded under the
    candidate whose least-squares residual is smallest: that distance, every time, and the
    targets come back; the run's own distance alone does worse."""
    from omegaconf import OmegaConf

    from nlos_learn.data import BasisStream
    from nlos_learn.decoders.refine import GeometrySearch, LatticeDecoder, LikelihoodSearch
    from nlos_learn.methods import stack_of

    run_dir, cfg = noisy_run
    parts, info = split_datasets(cfg.data)
    d0 = float(info.corpus_config["scene"]["target"]["distance"])
    moved = OmegaConf.create(info.corpus_config)
    moved.scene.target.distance = d0 + 0.03
    stream = BasisStream(moved, basis_cache=cfg.data.basis_cache)
    values = [d0, d0 + 0.015, d0 + 0.03, d0 + 0.045]
    search = GeometrySearch(
        OmegaConf.to_container(moved),
        "scene.target.distance",
        values,
        "all",
        cfg.data.basis_cache,
    )
    fixed = LatticeDecoder(LikelihoodSearch(info.corpus_config, "all", cfg.data.basis_cache))
    found = wrong = 0
    for i in range(8):
        x, f = stream[i]
        y = stack_of(x[None], x.shape[0] // 3)
        truth = f[0].numpy().reshape(-1) > 0.5
        found += np.array_equal(search(y) > 0.5 * search.likelihood.prior.value, truth)
        # (the run's decoder sees the stack in the moved scene's units: geometry and gain off)
        wrong += np.array_equal(fixed(y) > 0.5 * fixed.likelihood.prior.value, truth)
    assert search.chosen == [values[2]] * 8
    assert found == 8 and wrong < found
    s = evaluate(
        compose(
            [
                f"run_dir={run_dir}",
                "method=lattice",
                f"geometry.candidates=[{d0}]",
                "figure=0",
                "fps_iters=2",
                f"out_dir={tmp_path / 'g'}",
            ],
            config_name="eval",
        )
    )
    assert s["geometry_chosen"] == {f"{d0:g}": s["n"] + 2 + 5} and s["exact_rate"] == 1.0
    for over, message in (
        (["method=tikhonov", "geometry.candidates=[0.4]"], "geometry.candidates=[0.4]: only with"),
        (["method=lattice", "geometry.key=scene.name", "geometry.candidates=[1]"], "geometry.key="),
    ):
        with pytest.raises(ConfigError, match=message.replace("[", r"\[")):
            evaluate(compose([f"run_dir={run_dir}", *over, "figure=0"], config_name="eval"))


def test_eval_on_hand_made_targets_and_a_fresh_seed(run, tmp_path):
    """targets=<json>: those targets under the run's protocol, named in metrics.csv (clean
    4x4-cell stacks: TSVD recovers them exactly); seed=<n>: a test set of other targets;
    a malformed file is refused in one line naming the key."""
    run_dir, cfg = run
    hand = {
        "bar": [[1, 1, 1, 1], [0] * 4, [0] * 4, [0] * 4],
        "dot": [[0] * 4, [0, 1, 0, 0], [0] * 4, [0] * 4],
    }
    path = tmp_path / "t.json"
    path.write_text(json.dumps(hand))
    common = [f"run_dir={run_dir}", "method=tsvd", "solver.rtol=1e-7", "fps_iters=1", "figure=0"]
    s = evaluate(
        compose([*common, f"targets={path}", f"out_dir={tmp_path / 'h'}"], config_name="eval")
    )
    rows = read_csv(tmp_path / "h" / "metrics.csv")
    assert [r["index"] for r in rows] == ["bar", "dot"] and s["n"] == 2 and s["exact_rate"] == 1.0
    own = first_test_prediction(run_dir, cfg)[1]
    fresh = evaluate(compose([*common, "seed=7", f"out_dir={tmp_path / 's'}"], config_name="eval"))
    assert fresh["n"] == 4 and fresh["config"]["seed"] == 7
    from nlos_learn.evaluate import prepare

    data = prepare(compose([*common, "seed=7"], config_name="eval"))[0]
    assert not np.array_equal(target_images(data[0][1][None], [own.shape])[0][0, 0].numpy(), own)
    path.write_text(json.dumps({"bad": [[1, 2], [0, 0]]}))
    with pytest.raises(ConfigError, match=r"^targets=.*needs \{name: 4x4 0/1 rows\}"):
        evaluate(compose([*common, f"targets={path}"], config_name="eval"))


def test_eval_builds_decoders_from_the_assumed_scene(noisy_run, tmp_path):
    """A test corpus made with the board 10 cm further than the run's: nlos-eval builds the
    lattice decoder from the run's config (what its user assumes), never from the corpus's
    truth, says so in ``mismatch`` and recovers fewer targets; the same corpus with
    ``assume.scene.target.distance`` set to its value has no mismatch and recovers every
    target. A key outside the run's physics config is refused in one line."""
    from nlos_render.corpus.config import compose as compose_corpus
    from nlos_render.corpus.writer import generate

    run_dir, cfg = noisy_run
    d0 = float(split_datasets(cfg.data)[1].corpus_config["scene"]["target"]["distance"])
    d1 = round(d0 + 0.1, 6)
    moved = [*GEN4_LIST, *PER_STACK_30DB, f"scene.target.distance={d1}"]
    corpus_dir = tmp_path / "moved"
    generate(compose_corpus([*moved, f"corpus.basis_cache={cfg.data.basis_cache}"]), corpus_dir)
    common = [f"run_dir={run_dir}", "method=lattice", "figure=0", "fps_iters=1", "warmup=0"]
    common += [f"corpus_dir={corpus_dir}", "calibrate.enabled=false"]  # the assumption alone
    nominal = evaluate(compose([*common, f"out_dir={tmp_path / 'a'}"], config_name="eval"))
    assert nominal["mismatch"] == {"scene.target.distance": [d0, d1]}
    assert nominal["peak_ratio"] < 1.0  # the further board's stacks are dimmer, and seen so
    assert nominal["exact_rate"] < 1.0
    told = evaluate(
        compose(
            [*common, f"assume.scene.target.distance={d1}", f"out_dir={tmp_path / 'b'}"],
            config_name="eval",
        )
    )
    assert told["mismatch"] == {} and told["peak_ratio"] == 1.0 and told["exact_rate"] == 1.0
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["mismatch"] == {}
    for key in ("scene.target.distanc", "corpus.n"):
        with pytest.raises(ConfigError, match=rf"^assume\.{key}=5: is no key of the run's"):
            evaluate(compose([*common, f"assume.{key}=5"], config_name="eval"))


def test_eval_calibrates_on_known_targets_and_scores_the_rest(noisy_run, tmp_path):
    """A test corpus whose board sits 2 cm sideways of the run's: with ``calibrate.known=1``
    (which adds the lateral offset to the fitted keys) the first test sample's truth
    calibrates the decoder and is not scored (n one less, indices from 1), the offset moves
    more than 1 cm toward the truth (one 16 px capture pins it to a few mm here) and every
    other target is recovered (from the stacks alone the offset stays put and targets are
    missed: tests/test_calibrate.py). Too many known samples, or a method that does not
    calibrate: one line."""
    from nlos_render.corpus.config import compose as compose_corpus
    from nlos_render.corpus.writer import generate

    run_dir, cfg = noisy_run
    moved = [*GEN4_LIST, *PER_STACK_30DB, "scene.target.center=[0.02,0.0]"]
    corpus_dir = tmp_path / "sideways"
    generate(compose_corpus([*moved, f"corpus.basis_cache={cfg.data.basis_cache}"]), corpus_dir)
    common = [f"run_dir={run_dir}", "method=lattice", "figure=0", "fps_iters=1", "warmup=0"]
    common += [f"corpus_dir={corpus_dir}", "calibrate.fit=[scene.target.distance]"]
    out = tmp_path / "known"
    got = evaluate(compose([*common, "calibrate.known=1", f"out_dir={out}"], config_name="eval"))
    assert got["mismatch"] == {"scene.target.center": [[0.0, 0.0], [0.02, 0.0]]}
    assert got["calibration_targets"] == 1 and got["n"] == 3 and got["exact_rate"] == 1.0
    assert 0.01 < got["calibration"]["joint"]["scene.target.center.0"] < 0.03
    assert len(got["calibration"]["known_gains"]) == 1
    assert (out / "metrics.csv").read_text().splitlines()[1].startswith("1,")
    with pytest.raises(ConfigError, match=r"^calibrate\.known=4: leaves none of the split's 4"):
        evaluate(compose([*common, "calibrate.known=4"], config_name="eval"))
    with pytest.raises(ConfigError, match=r"^calibrate\.known=1: needs method=lattice"):
        compose([*common, "calibrate.known=1", "method=tikhonov"], config_name="eval")


def test_eval_decodes_interreflected_light_with_the_pair_term_decoder(noisy_run, tmp_path):
    """A test corpus with every wall <-> board order (transport.orders=-1): as assumed (three
    bounces) the mismatch says so; assuming the radiosity model, the lattice method is the
    pair-term decoder and recovers every target, self-calibrated (calibrate_pairs.py) after a
    known capture too, and from the stacks alone."""
    from nlos_render.corpus.config import compose as compose_corpus
    from nlos_render.corpus.writer import generate

    run_dir, cfg = noisy_run
    lit = [*GEN4_LIST, *PER_STACK_30DB, "transport.orders=-1"]
    corpus_dir = tmp_path / "lit"
    generate(compose_corpus([*lit, f"corpus.basis_cache={cfg.data.basis_cache}"]), corpus_dir)
    common = [f"run_dir={run_dir}", "method=lattice", "figure=0", "fps_iters=1", "warmup=0"]
    common += [f"corpus_dir={corpus_dir}"]
    off = [*common, "calibrate.enabled=false"]
    three = evaluate(compose([*off, f"out_dir={tmp_path / 'a'}"], config_name="eval"))
    assert three["mismatch"] == {"transport.orders": [0, -1]}
    told = [*off, "assume.transport.orders=-1", f"out_dir={tmp_path / 'b'}"]
    pair = evaluate(compose(told, config_name="eval"))
    assert pair["mismatch"] == {} and pair["exact_rate"] == 1.0
    told = [*common, "assume.transport.orders=-1", f"out_dir={tmp_path / 'c'}"]
    told += ["calibrate.known=1"]  # under the radiosity model, from one known capture first
    calibrated = evaluate(compose(told, config_name="eval"))
    assert calibrated["exact_rate"] == 1.0 and calibrated["calibration_targets"] == 1
    assert "pair_terms" in calibrated and "calibrate" in calibrated and calibrated["n"] == 3
    told = [*common, "assume.transport.orders=-1", f"out_dir={tmp_path / 'd'}"]
    alone = evaluate(compose(told, config_name="eval"))  # from the stacks alone
    assert alone["exact_rate"] == 1.0 and alone["n"] == 4
    assert "scene.target.distance" in alone["calibration"]["joint"]
    searched = alone["calibration"]["searched"]  # the coarse search: the assumption first
    assumed_distance = float(compose_corpus(lit).scene.target.distance)
    assert searched[0]["scene.target.distance"] == pytest.approx(assumed_distance)
    assert len(searched) >= 1 + 2 * 3  # the assumption, then every key polled both ways
    with pytest.raises(ConfigError, match=r"^calibrate\.profile=-1: must be >= 0"):
        compose([*told, "calibrate.profile=-1"], config_name="eval")


def test_mismatch_lists_every_physics_key_that_differs():
    from nlos_learn.assumption import mismatch

    a = {"scene": {"target": {"distance": 0.1}, "laser": {"power": 1.0}}, "corpus": {"n": 5}}
    b = {"scene": {"target": {"distance": 0.1}, "laser": {"power": 0.95}}, "corpus": {"n": 9}}
    assert mismatch(a, a) == {}
    assert mismatch(a, b) == {"scene.laser.power": [1.0, 0.95]}  # corpus.n is bookkeeping
    b["noise"] = {"snr_db": 20.0}
    assert mismatch(a, b)["noise.snr_db"] == [None, 20.0]


def test_posterior_under_every_order_is_the_pair_term_bound(tmp_path):
    """method=posterior on a streamed run whose light carries every wall <-> board order: the
    pair-term search on the exact energy, target for target nlos-bound transport.orders=-1's
    (whose estimator test_pair_bound checks against the posterior enumerated state by state).
    The linear posterior refuses that light in one line instead of decoding it with the cells
    alone (it did: 0 of 4 exact in the attainable scene where this recovers 4 of 4)."""
    from conftest import bound_config

    from nlos_learn.bayes.bound import problem
    from nlos_learn.bayes.pair_bound import measure_pair_terms
    from nlos_learn.config import validate_bound
    from nlos_learn.methods import stream_indices

    lit = [*GEN4_LIST, *PER_STACK_30DB, "transport.orders=-1"]
    gen = "[" + ",".join(f'"{o}"' for o in lit) + "]"
    cfg = tiny(tmp_path, "train.epochs=1", f"data.generate={gen}")
    train(cfg, tmp_path / "run")
    common = [f"run_dir={tmp_path / 'run'}", "method=posterior", "figure=0", "fps_iters=1"]
    s = evaluate(compose([*common, "warmup=0", "progress=false"], config_name="eval"))
    assert s["engine"] == "pair_terms" and s["mismatch"] == {} and s["n"] == 4
    size = "[" + ",".join(str(v) for v in s["metric_size"]) + "]"
    b = bound_config(*lit, "bound.targets=4", f"bound.metric_size={size}", "progress=false")
    b.corpus.basis_cache = cfg.data.basis_cache
    validate_bound(b)
    bound = measure_pair_terms(b)
    assert s["exact_rate"] == bound["exact_rate"]
    assert s["better_than_truth_rate"] == bound["better_than_truth_rate"]
    assert s["mean_ssim"] == pytest.approx(bound["posterior_ssim"], abs=1e-9)
    assert s["map_ssim"] == pytest.approx(bound["map_ssim"], abs=1e-9)
    with pytest.raises(ConfigError, match=r"^posterior\.engine='tempering': under transport"):
        evaluate(compose([*common, "posterior.engine=tempering"], config_name="eval"))
    parts, _ = split_datasets(cfg.data)
    stream, idx = stream_indices(parts["test"])
    assert list(idx) == bound["indices"]  # the same targets and noise
    with pytest.raises(ConfigError, match=r"^transport\.orders=-1: the linear posterior"):
        problem(stream.cfg, idx)
