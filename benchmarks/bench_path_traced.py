"""Path-traced test sets: the stacks Mitsuba sends, every path through a lit cell up to the
depth ``transport=auto`` picks (``transport.estimator=cell_paths``), at the paper's protocol
(32 px stacks of 8 x 8 binned sensor pixels), decoded beside the same targets rendered by the
radiosity model and the three-bounce form, with the same camera-noise draws.

    .venv/bin/python benchmarks/bench_path_traced.py                   # 3 scenes, ~1 h
    .venv/bin/python benchmarks/bench_path_traced.py --scenes default --targets 200 \
        --spp 1280 --stem path_traced_default              # a full test set, ~1 h

Per scene it reports the render time per stack, the estimator's agreement with the radiosity
model (total light, in standard errors), and its Monte Carlo noise against the camera's: both
per pixel, MC from a second render (another seed) of the first ``--noise-stacks`` stacks, the
camera from two noise draws of the same clean stack; the ratio is sqrt(mean var_MC / mean
var_camera). Then the lattice decoder of the three-bounce model, the pair-term decoder
(every order) and Tikhonov (rel_lambda 1e-6, Table 1's value; f clipped to [0, 1]) on either
model's basis, on each light. Stacks are kept in outputs/bench/path_traced/<scene>_depth<N>.npz
(reused when their settings match). Writes benchmarks/results/<--stem>.{md,json}.

``--three-bounce closed`` (the default) takes the paths wall -> cell -> spot from the closed form
and traces the longer ones (``transport.three_bounce=closed``): where the three-bounce light
dominates (0.3 m and beyond) most of the Monte Carlo noise goes with it. The closed form is
checked in each scene against the same paths traced (``three_bounce_vs_closed``, z over the
first ``--noise-stacks`` stacks); ``--three-bounce traced`` traces every path.

``--quadrature closed`` builds every model and decoder at the set's closed quadrature
(CLOSED_ORDERS: a binned pixel's mean, as the set and a camera take it) instead of the recorded
results' (``REFERENCE_SETTINGS``: the pixel's centre, chi2 52 a stack off the camera's light in
the attainable scene; ``bench_quadrature.py``); ``--quadrature default`` at the package's
default (the pixel's mean on 2 x 2 nodes, chi2 0.076 there). ``--shared B --render-only``
renders and stores a shared set without decoding it; a later run with more batches extends it.
The studies of the sets (``bench_path_traced_{posterior,calibrated,learned}.py``) read a stored
set through ``_stored_sets.py``: ``--set-depth``, ``--shared``, ``--tail``, ``--quadrature``.
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import numpy as np
from _common import quiet, table, write_results
from _scoring import cell_scores, paired_exact
from bench_light import CACHE, PROTOCOL, model

from nlos_learn.bayes.bound import test_indices
from nlos_learn.decoders.interreflection import PairTermDecoder
from nlos_learn.decoders.refine import LatticeDecoder
from nlos_learn.decoders.solvers import Tikhonov
from nlos_render.corpus.config import compose
from nlos_render.corpus.sampler import Sampler
from nlos_render.mitsuba.cell_paths import REVISION
from nlos_render.mitsuba.transport import CLOSED_ORDERS, MitsubaTransport
from nlos_render.transport.auto import depth_for, omitted_light

ROOT = Path(__file__).resolve().parents[1]
STACKS = ROOT / "outputs" / "bench" / "path_traced"
SCENES = {
    "attainable": ["scene=attainable"],
    "0.3 m": ["scene.target.distance=0.3"],
    "default": [],
}
RENDER_COLUMNS = [
    "scene",
    "max_depth",
    "spp",
    "targets",
    "seconds_per_stack",
    "total_vs_model",
    "z",
    "mc_over_camera",
    "three_bounce",
    "three_bounce_vs_closed",
    "z3",
    "tail",
]
# the models' quadrature (the truth's stacks, the decoders' bases): the recorded results'
# (REFERENCE_SETTINGS: a binned pixel's centre), the package's default (a binned pixel's mean
# on 2 x 2 nodes: chi2 0.076 a stack against the camera noise in the attainable scene, 3e-5 in
# the default one; results/quadrature.md) or the one the set's closed three-bounce part is made
# at (CLOSED_ORDERS: every integral to ~3e-6; its pair terms 4x the nodes, the posterior's
# descents ~3x the time: 18 s a default-scene stack against 6.2)
QUADRATURES = {
    "reference": [],
    "default": ["transport.pixel_order=0"],
    "closed": [
        f"transport.{k}_order={v}"
        for k, v in zip(("cell", "pixel", "spot"), CLOSED_ORDERS, strict=True)
    ],
}
DECODE_COLUMNS = ["scene", "light", "decoder", "exact", "ssim", "psnr", "seconds_per_stack"]
TRACED = "path traced (cell_paths)"  # the set's light
FMT = {
    "seconds_per_stack": "{:.2f}",
    "total_vs_model": "{:.5f}",
    "z": "{:+.1f}",
    "three_bounce_vs_closed": "{:.5f}",
    "z3": "{:+.1f}",
    "mc_over_camera": "{:.2f}",
    "exact": "{:.3f}",
    "ssim": "{:.4f}",
    "psnr": "{:.2f}",
    "p": "{:.3f}",
}


def preset_of(label: str, quadrature: str) -> list[str]:
    """The overrides of a set's models: its scene's preset, then the QUADRATURES entry."""
    return [*SCENES[label], *QUADRATURES[quadrature]]


def model_arguments(ap) -> None:
    """``--tail`` (the model's orders past a shared set's depth added to it, or none) and
    ``--quadrature`` (the key of QUADRATURES the models and decoders are built at)."""
    ap.add_argument(
        "--tail",
        default="none",
        choices=["none", "model"],
        help="with --shared: add the radiosity model's orders past the set's depth",
    )
    ap.add_argument(
        "--quadrature",
        default="reference",
        choices=list(QUADRATURES),
        help="the models' and decoders' quadrature: the recorded results' (a binned pixel's "
        "centre), the package default's (its mean, 2 x 2 nodes) or the set's closed part's "
        "(CLOSED_ORDERS)",
    )


def traced(cfg, depth: int, spp: int, three_bounce: str) -> MitsubaTransport:
    """The sets' estimator: cell_paths at ``depth``, ``spp``, the independent sampler."""
    return MitsubaTransport.from_config(
        cfg,
        estimator="cell_paths",
        max_depth=depth,
        spp=spp,
        sampler="independent",
        three_bounce=three_bounce,
    )


def quadrature_offset(pt, three, f) -> np.ndarray:
    """(L, H, W) float64: the three-bounce light of cell values ``f`` at the quadrature that
    ``pt`` (three_bounce="closed") adds (CLOSED_ORDERS), minus the model ``three``'s (orders 0,
    the corpus's quadrature): what a model stack needs to carry a closed set's light."""
    return pt.closed_form().render(np.reshape(f, -1)).numpy() - three.render(f).numpy()


def three_bounce_check(pt, stacks, seed0):
    """The closed form's three-bounce light against the same paths traced (``pt``'s scene,
    spp and sampler, max_depth 3) on ``stacks`` [(index, f)]: (mean ratio of the totals,
    its distance from 1 in standard errors)."""
    three = MitsubaTransport(
        pt.scene, pt.spot, estimator="cell_paths", max_depth=3, spp=pt.spp, sampler=pt.sampler
    )
    r = np.array(
        [
            three.render(f, seed=seed0 + int(i)).sum() / pt.closed_form().render(f).numpy().sum()
            for i, f in stacks
        ]
    )
    return float(r.mean()), float((r.mean() - 1) / (r.std(ddof=1) / np.sqrt(len(r))))


def stacks_path(label: str, depth: int) -> Path:
    """Where a set's stacks are kept: per scene, per depth."""
    return STACKS / f"{label.replace(' ', '_')}_depth{depth}.npz"


def shared_path(label: str, depth: int) -> Path:
    """Where a shared render's batches (:func:`render_shared_set`) are kept: per scene, depth."""
    return STACKS / f"{label.replace(' ', '_')}_shared_depth{depth}.npz"


def auto_depth(label: str, cap: int = 9, truth=None) -> int:
    """The depth ``transport=auto`` (its default tolerances) picks for a set: for its first
    test target, at most ``cap`` (``truth``: the set's Sampler, if the caller has it)."""
    cfg = set_config(label)
    truth = truth or Sampler(cfg)
    f0 = truth.target_of(int(test_indices(cfg, 1)[0]))[1].reshape(-1)
    t = compose(["transport=auto"]).transport
    return depth_for(omitted_light(cfg, f0), t.tolerance, t.noise_tolerance, cap)


def render_set(label, n, spp, cap, noise_stacks, three_bounce, forced=0, extra=()):
    """(truth Sampler, indices, path-traced clean stacks (T, L, H, W), the render row); the
    depth ``transport=auto`` picks (at most ``cap``), or ``forced``; the models with the
    overrides ``extra``."""
    cfg = set_config(label, extra)
    truth = Sampler(cfg)
    idx = test_indices(cfg, n)
    f0 = truth.target_of(int(idx[0]))[1]
    depth = forced or auto_depth(label, cap, truth)
    pt = traced(cfg, depth, spp, three_bounce)
    path = stacks_path(label, depth)
    key = np.array([n, spp, depth, noise_stacks, three_bounce == "closed", REVISION])
    kept = np.load(path) if path.exists() else None
    if kept is not None and not np.array_equal(kept["key"][1:], key[1:]):
        kept = None  # other settings: render the set again
    if kept is not None and int(kept["key"][0]) >= n:
        Y, Y2, sec = kept["Y"][:n], kept["Y2"], float(kept["seconds"])
    else:
        # a stack's seed is its index, so a set's first stacks are a smaller set's: keep those
        if kept is not None:
            Y, Y2, sec = kept["Y"], kept["Y2"], float(kept["seconds"])
        else:
            Y, Y2, sec = None, None, 0.0
        done = 0 if Y is None else len(Y)
        pt.render(f0.reshape(-1), seed=1)  # compile the kernel outside the timing
        t0 = time.perf_counter()
        new = [pt.render(truth.target_of(int(i))[1].reshape(-1), seed=int(i)) for i in idx[done:]]
        sec = (sec * done + time.perf_counter() - t0) / n
        Y = np.concatenate([Y, np.stack(new)]) if done else np.stack(new)
        if Y2 is None:
            Y2 = np.stack(
                [
                    pt.render(truth.target_of(int(i))[1].reshape(-1), seed=int(i) + 2**30)
                    for i in idx[:noise_stacks]
                ]
            )
        STACKS.mkdir(parents=True, exist_ok=True)
        np.savez(path.with_suffix(".tmp.npz"), Y=Y, Y2=Y2, seconds=sec, key=key)
        path.with_suffix(".tmp.npz").replace(path)
    # agreement of the totals with the model, in standard errors of the paired MC difference
    # the radiosity model truncated at the same depth (orders = (depth - 3) / 2), its
    # three-bounce part at the set's quadrature where the set takes that part from the closed
    # form (CLOSED_ORDERS against the corpus's: ~3e-4 of the light at 0.3 m)
    model = truth.factors.transport.with_orders((depth - 3) // 2)
    three = model.with_orders(0)

    def model_total(f):
        tot = float(model.render(f).sum())
        if three_bounce == "closed":
            tot += float(quadrature_offset(pt, three, f).sum())
        return tot

    model_tot = np.array([model_total(truth.target_of(int(i))[1]) for i in idx])
    ratio = Y.sum((1, 2, 3)) / model_tot
    se_one = np.std(Y[: len(Y2)].sum((1, 2, 3)) - Y2.sum((1, 2, 3)), ddof=1) / np.sqrt(2)
    se = np.sqrt(np.mean((se_one / model_tot) ** 2) / n)
    # MC noise against the camera's, per pixel
    mc_var = np.mean((Y[: len(Y2)] - Y2) ** 2) / 2
    cam = camera_variance(truth, idx[: len(Y2)], Y)
    row = {
        "scene": label,
        "max_depth": depth,
        "spp": spp,
        "targets": n,
        "seconds_per_stack": sec,
        "total_vs_model": float(ratio.mean()),
        "z": float((ratio.mean() - 1) / se),
        "mc_over_camera": float(np.sqrt(mc_var / cam)),
        "three_bounce": three_bounce,
    }
    if three_bounce == "closed":
        stacks = [(i, truth.target_of(int(i))[1].reshape(-1)) for i in idx[:noise_stacks]]
        row["three_bounce_vs_closed"], row["z3"] = three_bounce_check(pt, stacks, 2**29)
    print(row, flush=True)
    return truth, idx, Y, row


def render_shared_set(
    label, n, spp, batches, depth, three_bounce, noise_stacks=8, tail=False, extra=()
):
    """(truth Sampler, indices, clean stacks (T, L, H, W), the render row, the set's Monte
    Carlo residual (T, L, H, W)): the set from one shared render (``--shared``:
    :mod:`nlos_render.mitsuba.shared_paths`, ``batches`` tallies of ``spp`` samples a pixel,
    with ``tail`` the radiosity model's orders past ``depth`` added to every stack,
    seed 1; the models with the overrides ``extra``). The residual is the batches' contrast
    (+1, -1, +1, ...) / B, independent of their mean and of its variance: "model + residual"
    carries the set's Monte Carlo noise on the model's light."""
    from nlos_render.mitsuba.shared_paths import TALLY_REVISION, closed_light, tally_batches

    cfg = set_config(label, extra)
    truth = Sampler(cfg)
    idx = test_indices(cfg, n)
    pt = traced(cfg, depth, spp, three_bounce)
    F = np.stack([truth.target_of(int(i))[1].reshape(-1) for i in idx])
    path = shared_path(label, depth)
    key = np.array([n, spp, depth, batches, three_bounce == "closed", REVISION, TALLY_REVISION])
    kept = np.load(path) if path.exists() else None
    runs, sec = np.zeros((0, n, pt.scene.n_spots, *pt.scene.shape), np.float32), 0.0
    if kept is not None and np.array_equal(np.delete(kept["key"], 3), np.delete(key, 3)):
        runs, sec = (
            kept["runs"][:batches],
            float(kept["seconds"]) * min(1, batches / len(kept["runs"])),
        )
    if len(runs) < batches:  # batch b's seed is b's: a render extends by more batches
        t0 = time.perf_counter()
        more = tally_batches(pt, F, seed=1, batches=batches - len(runs), start=len(runs))
        sec += time.perf_counter() - t0
        runs = np.concatenate([runs, more.astype(np.float32)])
        STACKS.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, runs=runs, seconds=sec, key=key)
        tmp.replace(path)
    runs = runs.astype(np.float64)  # as stored: a rerun reads the same values
    B = len(runs)
    sign = np.where(np.arange(B) % 2 == 0, 1.0, -1.0)[:, None, None, None, None]
    residual = (sign * runs).sum(axis=0) / B if B % 2 == 0 else None
    Y = runs.mean(axis=0)
    model = truth.factors.transport.with_orders((depth - 3) // 2)
    three = model.with_orders(0)
    ref = np.stack([model.render(f).numpy() for f in F])
    closed = closed_light(pt, F)
    if closed is not None:
        Y = Y + closed
        ref = ref + closed - np.stack([three.render(f).numpy() for f in F])
    # the set's mean ratio per batch: its spread holds the errors the targets share
    ref_tot = ref.sum((1, 2, 3))
    closed_tot = 0.0 if closed is None else closed.sum((1, 2, 3))
    per_batch = ((runs.sum(axis=(2, 3, 4)) + closed_tot) / ref_tot).mean(axis=1)  # (B,)
    ratio = Y.sum((1, 2, 3)) / ref_tot
    se = per_batch.std(ddof=1) / np.sqrt(B)
    mc_var = runs.var(axis=0, ddof=1).mean() / B
    cam = camera_variance(truth, idx[:noise_stacks], Y)
    row = {
        "scene": label,
        "max_depth": depth,
        "spp": spp * B,
        "targets": n,
        "seconds_per_stack": sec / n,
        "total_vs_model": float(ratio.mean()),
        "z": float((ratio.mean() - 1) / se),
        "mc_over_camera": float(np.sqrt(mc_var / cam)),
        "three_bounce": three_bounce,
        "seconds": sec,
    }
    row["tail"] = "model" if tail else "none"
    if tail:  # the orders past the set's depth, from the model the decoders assume
        full = truth.factors.transport
        Y = Y + np.stack([full.render(f).numpy() - model.render(f).numpy() for f in F])
    print(row, flush=True)
    return truth, idx, Y.astype(np.float32), row, residual


def camera_variance(truth, idx, Y) -> float:
    """The camera noise's variance per pixel, averaged over the clean stacks ``Y`` of the
    targets ``idx`` (as many as ``idx``): two draws of each (seeds i and i + 2^30)."""
    cam = []
    for i, y in zip(idx, Y, strict=False):
        a, _ = truth.capture(np.asarray(y, np.float32), int(i))
        b, _ = truth.capture(np.asarray(y, np.float32), int(i) + 2**30)
        cam.append(np.mean((a - b) ** 2) / 2)
    return float(np.mean(cam))


def set_config(label: str, extra=()):
    """The corpus config of a scene's set: the protocol, the preset, every order, then the
    overrides ``extra``."""
    over = ["transport.orders=-1", f"corpus.basis_cache={CACHE}"]
    return compose([*PROTOCOL, *SCENES[label], *over, *extra])


def clipped(solver):
    """A linear solver's f, clipped to the cells' range [0, 1]."""
    return lambda y: np.clip(solver(y), 0.0, 1.0)


def camera(truth, y, index: int) -> tuple[np.ndarray, float]:
    """(noisy stack (L, H, W), gain k) of the clean stack ``y`` under sample ``index``'s camera
    draw: its own seed, as ``truth.sample(index)`` captures the model's stack (so two lights of
    a target share the draw; the exact sampler keeps it to ~2% of the noise for stacks 4e-7
    apart)."""
    return truth.capture(np.asarray(y, np.float32), truth.target_of(int(index))[0])


def noisy_lights(preset, truth, idx, Y, residual=None) -> dict[str, list[np.ndarray]]:
    """{light: [noisy stack (L, H, W)]} of the targets ``idx``: the path-traced clean stacks
    ``Y`` with ``truth``'s (the set's Sampler) camera noise, and the radiosity model's and the
    three-bounce form's stacks of the same targets with the same noise draws; with the set's
    Monte Carlo ``residual`` (T, L, H, W) also the model's clean stacks plus it."""
    three = Sampler(compose([*PROTOCOL, *preset, f"corpus.basis_cache={CACHE}"]))
    lights = {
        TRACED: [camera(truth, y, i)[0] for i, y in zip(idx, Y, strict=True)],
        "radiosity model": [truth.sample(int(i)).y for i in idx],
        "three-bounce model": [three.sample(int(i)).y for i in idx],
    }
    if residual is not None:
        transport = truth.factors.transport
        lights["radiosity model + the set's MC residual"] = [
            camera(truth, transport.render(truth.target_of(int(i))[1]).numpy() + r, i)[0]
            for i, r in zip(idx, residual, strict=True)
        ]
    return lights


def decode_rows(label, preset, truth, idx, Y, max_nodes, residual=None):
    """Each decoder on the path-traced stacks and on the two models' stacks of the same targets
    with the same noise draws (and the model's plus the set's Monte Carlo ``residual``)."""
    _, like3, _ = model(preset, 0)
    _, like_ir, s_ir = model(preset, -1)
    lights = noisy_lights(preset, truth, idx, Y, residual)
    decoders = {
        "three-bounce lattice": (lambda: LatticeDecoder(like3, max_nodes=max_nodes), like3),
        "pair-term decoder": (
            lambda: PairTermDecoder(like_ir, s_ir.factors, max_nodes=max_nodes),
            like_ir,
        ),
        "three-bounce Tikhonov": (lambda: clipped(Tikhonov(like3.A, rel_lambda=1e-6)), like3),
        "radiosity-basis Tikhonov": (
            lambda: clipped(Tikhonov(like_ir.A, rel_lambda=1e-6)),
            like_ir,
        ),
    }
    T = np.stack([(truth.target_of(int(i))[1].reshape(-1) > 0.5) for i in idx]).astype(float)
    cells = tuple(truth.cfg.scene.target.cells)
    rows, estimates = [], {}
    for light, stacks in lights.items():
        for name, (make, like) in decoders.items():
            dec = make()
            t0 = time.perf_counter()
            F = np.stack([dec(np.asarray(y, np.float64).reshape(-1) / like.peak) for y in stacks])
            sec = (time.perf_counter() - t0) / len(stacks)
            estimates[light, name] = F
            row = {"scene": label, "light": light, "decoder": name}
            row |= cell_scores(F, T, cells) | {"seconds_per_stack": sec}
            if residual is not None and light != TRACED:  # exact targets against the set's
                row |= paired_exact(estimates[TRACED, name], F, T)
            rows.append(row)
            print(row, flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--targets", type=int, default=200)
    ap.add_argument("--spp", type=int, default=64, help="samples per 32 px stack pixel")
    ap.add_argument("--max-depth", type=int, default=9, help="cap on auto's depth")
    ap.add_argument("--depth", type=int, default=0, help="render to this depth (0: auto's)")
    ap.add_argument("--noise-stacks", type=int, default=8)
    ap.add_argument(
        "--three-bounce",
        default="closed",
        choices=["closed", "traced"],
        help="wall -> cell -> spot from the closed form (its noise removed), or traced",
    )
    ap.add_argument(
        "--shared",
        type=int,
        default=0,
        metavar="B",
        help="render each set once for all its targets (shared_paths): B batches of --spp",
    )
    model_arguments(ap)
    ap.add_argument(
        "--render-only",
        action="store_true",
        help="render and store the sets, print their render rows, decode nothing, write no "
        "results (a long --shared render in steps: each run extends the stored one)",
    )
    ap.add_argument("--max-nodes", type=int, default=2_000_000, help="lattice search budget")
    ap.add_argument("--stem", default="path_traced", help="results/<stem>.{md,json}")
    args = ap.parse_args()
    quiet()
    t0 = time.perf_counter()
    renders, decodes = [], []
    quad = QUADRATURES[args.quadrature]
    for label in args.scenes:
        preset = preset_of(label, args.quadrature)
        residual = None
        if args.shared:
            depth = args.depth or auto_depth(label, args.max_depth)
            truth, idx, Y, row, residual = render_shared_set(
                label,
                args.targets,
                args.spp,
                args.shared,
                depth,
                args.three_bounce,
                tail=args.tail == "model",
                extra=quad,
            )
        else:
            truth, idx, Y, row = render_set(
                label,
                args.targets,
                args.spp,
                args.max_depth,
                args.noise_stacks,
                args.three_bounce,
                args.depth,
                extra=quad,
            )
        renders.append(row)
        if args.render_only:
            continue
        decodes += decode_rows(
            label, preset, truth, idx, copy.deepcopy(Y), args.max_nodes, residual
        )
    if args.render_only:
        return
    md = (
        "# Path-traced test sets\n\n"
        f"{args.targets} test targets per scene at the paper's protocol (32 px, binning 8, "
        "SNR 15.76 dB), `transport.estimator=cell_paths`, "
        f"`transport.three_bounce={args.three_bounce}`, independent sampler, "
        + (
            f"one render shared by the set's targets (`shared_paths`, {args.shared} batches of "
            f"{args.spp} spp; `spp` below their sum; the Monte Carlo noise from the batches' "
            "spread, and their contrast as the set's residual), "
            if args.shared
            else f"{args.spp} spp, "
        )
        + (
            f"depth {args.depth} (forced)"
            if args.depth
            else f"the depth `transport=auto` picks (capped at {args.max_depth})"
        )
        + (
            "; the models and decoders at the set's closed quadrature (CLOSED_ORDERS, "
            f"{CLOSED_ORDERS}: cell, pixel, spot)"
            if args.quadrature == "closed"
            else "; the models and decoders at the recorded results' quadrature (a binned "
            "pixel's centre)"
        )
        + "; `benchmarks/bench_path_traced.py`. `total_vs_model`: the path-traced"
        " light over the radiosity model's at the same depth (under `closed` its three-bounce "
        "part at the set's quadrature; z: its distance from 1 in standard errors); "
        "`mc_over_camera`: the Monte Carlo noise per pixel over the camera's; "
        "`three_bounce_vs_closed`: the three-bounce paths traced over the closed form that "
        "`closed` adds (z3: in standard errors); `tail`: `model` where the model's orders past "
        "the set's depth are added to its stacks (`--tail model`).\n\n"
        "## Rendering\n\n" + table(renders, RENDER_COLUMNS, FMT) + "\n## Decoding\n\n"
        "The same targets and camera-noise draws on each light; every decoder knows the scene "
        f"exactly. Lattice search budget {args.max_nodes:g} nodes."
        + (
            " `gained` / `lost`: targets a light's decode recovers and the path-traced "
            "set's does not, and the reverse; `p`: two-sided exact test of the two."
            if args.shared
            else ""
        )
        + "\n\n"
        + table(decodes, DECODE_COLUMNS + ["gained", "lost", "p"] * bool(args.shared), FMT)
        + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    )
    write_results(args.stem, md, {"renders": renders, "decodes": decodes, "args": vars(args)})


if __name__ == "__main__":
    main()
