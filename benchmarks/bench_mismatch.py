"""How far the scene a decoder assumes may be off: the lattice decoder under the assumption
against the self-calibrating one (nlos_learn/decoders/calibrate.py), on test stacks of scenes
that differ from it by one calibration error each (board further, sideways, tilted, laser
weaker, spot wider), and against the one calibrated on a capture of one known target first (the
only fit that pins a sideways board), under the paper's protocol at CPU size (5-20 of 8x8
units, 25 spots, SNR 15.76 dB, a 256 px sensor read out 8x8-binned into 32 px stacks; the
reference noise: the exact sampler, a background capture per sample).

    .venv/bin/python benchmarks/bench_mismatch.py     # both scenes, 60 and 20 targets a row
    .venv/bin/python benchmarks/bench_mismatch.py --targets 200 --per-stack
    .venv/bin/python benchmarks/bench_mismatch.py --rows "board 5 mm sideways" \
        --stem mismatch_one_row                        # one row, its own results file
    .venv/bin/python benchmarks/bench_mismatch.py --scenes "attainable (board 0.1 m)" \
        --rows matched "board 5 mm sideways" --targets 8 # a quick look (~2 min)
    .venv/bin/python benchmarks/bench_mismatch.py --orders -1 ...  # under interreflection

``--orders -1``: the stacks and every decoder's model carry every wall <-> board order (the
light the stock path tracer sends, results/interreflection.md); the decoders are then the
pair-term decoder (decoders/interreflection.py) as assumed and self-calibrated under the
radiosity model (decoders/calibrate_pairs.py). Results: results/mismatch_interreflection.*.

Every decoder is built from the *assumed* scene only; the stacks come from the mismatched one
and reach the decoders as radiance over the assumed scene's reference peak (as nlos-eval
gives them). Writes benchmarks/results/mismatch.md and .json.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _common import PROTOCOL, quiet, table, write_results
from _scoring import cell_scores
from omegaconf import OmegaConf

from nlos_learn.bayes.bound import test_indices
from nlos_learn.decoders.calibrate import SelfCalibratingDecoder
from nlos_learn.decoders.calibrate_pairs import SelfCalibratingPairDecoder
from nlos_learn.decoders.interreflection import pair_term_decoder
from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch
from nlos_render.corpus.config import compose
from nlos_render.corpus.sampler import Sampler

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "outputs" / "bench" / "mismatch" / "basis"
SCENES = {"attainable (board 0.1 m)": ["scene=attainable"], "default (board 0.5 m)": []}
# row label -> overrides of the scene the stacks are made in (the decoders assume the preset);
# "spot width +20%": the wavelength x 1.2 widens the diffraction spot (Gaussian far field and
# Airy core, both proportional to it) by 20%
ROWS = {
    "matched": [],
    "board +2 mm": ["scene.target.distance={d2}"],
    "board +5 mm": ["scene.target.distance={d5}"],
    "board +10 mm": ["scene.target.distance={d10}"],
    "yaw 1 deg": ["scene.target.yaw=1.0"],
    "gain -2%": ["scene.laser.power={p98}"],
    "gain -5%": ["scene.laser.power={p95}"],
    "spot width +20%": ["scene.laser.wavelength={w120}"],
    "board +5 mm, gain -5%": ["scene.target.distance={d5}", "scene.laser.power={p95}"],
    "board 5 mm sideways": ["scene.target.center=[{x5},{y0}]"],
    "5 mm sideways, +5 mm, gain -5%": [
        "scene.target.center=[{x5},{y0}]",
        "scene.target.distance={d5}",
        "scene.laser.power={p95}",
    ],
}
# the lateral offset (1 cm spread): fitted by the decoder calibrated on a known target too
LATERAL = {"scene.target.center.0": 0.01, "scene.target.center.1": 0.01}
KNOWN = 1  # captures of known targets (from the same scene as the row's stacks)
SPREAD = {"scene.target.distance": 0.01, "scene.target.yaw": 1.0, "scene.target.pitch": 1.0}
COLUMNS = ["row", "decoder", "exact", "ssim", "psnr", "seconds_per_stack", "fitted"]
FMT = {"exact": "{:.3f}", "ssim": "{:.4f}", "psnr": "{:.2f}", "seconds_per_stack": "{:.2f}"}


def values(cfg) -> dict:
    d, p, w = (
        float(cfg.scene.target.distance),
        float(cfg.scene.laser.power),
        float(cfg.scene.laser.wavelength),
    )
    return {
        "d2": d + 0.002,
        "d5": d + 0.005,
        "d10": d + 0.010,
        "p98": 0.98 * p,
        "p95": 0.95 * p,
        "w120": 1.2 * w,
        "x5": float(cfg.scene.target.center[0]) + 0.005,
        "y0": float(cfg.scene.target.center[1]),
    }


def short(key: str) -> str:
    """A fitted key's label: distance, yaw, pitch, x, y."""
    tail = key.removeprefix("scene.target.")
    return {"center.0": "x", "center.1": "y"}.get(tail, tail)


def decode_all(decoder, Y) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    F = np.stack([decoder(y) for y in Y.T])
    return F, (time.perf_counter() - t0) / Y.shape[1]


def scene_rows(
    label, preset, n, per_stack, max_nodes, rows_wanted=None, orders=0, columns=("stacks", "known")
):
    cache = f"corpus.basis_cache={CACHE}"
    preset = [*preset, f"transport.orders={orders}"]
    assumed = compose([*PROTOCOL, *preset, cache])
    config = OmegaConf.to_container(assumed, resolve=True)
    like = LikelihoodSearch(config, "all", str(CACHE))
    idx = test_indices(assumed, n + KNOWN)  # the last KNOWN: the known calibration targets
    cells = tuple(assumed.scene.target.cells)
    rows = []
    for name, overrides in ROWS.items():
        if rows_wanted and name not in rows_wanted:
            continue
        over = [o.format(**values(assumed)) for o in overrides]
        truth = Sampler(compose([*PROTOCOL, *preset, *over, cache]))
        samples = [truth.sample(int(i)) for i in idx]
        Y = np.stack([s.y.reshape(-1).astype(np.float64) / like.peak for s in samples], 1)
        T = np.stack([(s.f.reshape(-1) > 0.5).astype(np.float64) for s in samples])
        known = (Y[:, n:], T[n:] * like.prior.value)
        Y, T = Y[:, :n], T[:n]
        if orders:  # the pair-term decoder, self-calibrated under the radiosity model
            Cal = SelfCalibratingPairDecoder
            nominal = pair_term_decoder(config, "all", str(CACHE), max_nodes=max_nodes)
        else:
            Cal, nominal = SelfCalibratingDecoder, LatticeDecoder(like, max_nodes=max_nodes)
        decoders = {"as assumed": nominal}
        joint_time = {}  # each joint fit's seconds
        if "stacks" in columns:
            cal = Cal(like, config, SPREAD, 0.05, basis_cache=str(CACHE))
            t0 = time.perf_counter()
            cal.calibrate(Y)
            joint_time[id(cal)] = time.perf_counter() - t0
            decoders["self-calibrated (joint, then per-stack gain)"] = cal
        if per_stack:
            decoders["self-calibrated per stack"] = Cal(
                like, config, SPREAD, 0.05, basis_cache=str(CACHE)
            )
        if "known" in columns:
            wide = Cal(like, config, SPREAD | LATERAL, 0.05, basis_cache=str(CACHE))
            t1 = time.perf_counter()
            wide.calibrate(Y, known=known)
            joint_time[id(wide)] = time.perf_counter() - t1
            decoders[f"self-calibrated after {KNOWN} known target, lateral offset too"] = wide
        for dname, dec in decoders.items():
            F, sec = decode_all(dec, Y)
            scores = cell_scores(F, T, cells)
            fitted = "-"
            calibrated = isinstance(dec, Cal)
            if calibrated:
                gains = [h["gain"] for h in dec.history]
                kept = np.mean([bool(h.get("assumed")) for h in dec.history])
                geo = dec.joint or {k: np.mean([h[k] for h in dec.history]) for k in SPREAD}
                fitted = (
                    ", ".join(f"{short(k)} {v:.4g}" for k, v in geo.items())
                    + f", gain {np.mean(gains):.4f} +- {np.std(gains):.4f}, assumed kept {kept:.2f}"
                )
                if dec.joint is not None:
                    sec += joint_time.get(id(dec), 0.0) / Y.shape[1]
            rows.append(
                {
                    "scene": label,
                    "row": name,
                    "decoder": dname,
                    **scores,
                    "seconds_per_stack": sec,
                    "fitted": fitted,
                    "joint": dec.joint if calibrated else None,
                }
            )
            print(
                f"{label} | {name} | {dname}: exact {scores['exact']:.3f}, "
                f"SSIM {scores['ssim']:.4f}, {sec:.2f} s/stack; {fitted}",
                flush=True,
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=60, help="test targets per row")
    ap.add_argument(
        "--default-targets", type=int, default=20, help="per row in the default scene (slower)"
    )
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--per-stack", action="store_true", help="also calibrate each stack alone")
    ap.add_argument(
        "--max-nodes",
        type=int,
        default=2_000_000,
        help="the as-assumed decoder's search budget (its default: 2e7)",
    )
    ap.add_argument("--rows", nargs="+", choices=list(ROWS), help="a subset of the rows")
    ap.add_argument(
        "--orders", type=int, default=0, choices=[0, -1], help="-1: every wall <-> board order"
    )
    ap.add_argument(
        "--calibrated",
        nargs="+",
        default=["stacks", "known"],
        choices=["stacks", "known"],
        help="the self-calibrated decoders beside the one as assumed: from the stacks alone, "
        "after a known capture",
    )
    ap.add_argument("--stem", help="results/<stem>.{md,json} (mismatch[_interreflection])")
    args = ap.parse_args()
    args.stem = args.stem or ("mismatch_interreflection" if args.orders else "mismatch")
    quiet()
    t0 = time.perf_counter()
    rows = []
    for label in args.scenes:
        n = args.default_targets if label.startswith("default") else args.targets
        rows += scene_rows(
            label,
            SCENES[label],
            n,
            args.per_stack,
            args.max_nodes,
            args.rows,
            args.orders,
            args.calibrated,
        )
    md = "# The lattice decoder against calibration error: as assumed and self-calibrated\n\n"
    fit_how = (
        "by a coarse search of the decodes' energy (4 stacks), then alternating decodes and fits"
        if args.orders
        else "by variable projection"
    )
    if args.orders:
        md = (
            "# Under interreflection: the pair-term decoder against calibration error, as "
            "assumed and self-calibrated under the radiosity model\n\n"
            "Stacks and decoders with every wall <-> board order (`--orders -1`): as assumed, "
            "the pair-term decoder; self-calibrated, decoders/calibrate_pairs.py (every fit "
            "made with f decoded or known, the model linear in the offsets). "
        )
    md += (
        f"{args.targets} test targets per row ({args.default_targets} in the default scene), "
        "paper protocol at CPU size; every decoder built "
        "from the assumed scene, the stacks from the mismatched one. Self-calibrated: distance, "
        "yaw and pitch (1-sigma spread 1 cm, 1 deg, 1 deg) fitted jointly over the row's stacks "
        f"{fit_how}, the gain integrated out per stack (sigma 5%), the assumed "
        "scene kept where it explains a stack better. After a known target: the same, first "
        f"fitted with the lateral offset (x, y; spread 1 cm) and per-capture gains to {KNOWN} "
        "capture of a known target from the row's scene (one more test target, not scored), "
        "which pins the lateral offset the stacks of unknown targets leave free. "
        "`benchmarks/bench_mismatch.py`; as-assumed "
        f"search budget {args.max_nodes:g} nodes.\n"
    )
    for label in args.scenes:
        md += f"\n## {label}\n\n" + table([r for r in rows if r["scene"] == label], COLUMNS, FMT)
    md += f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s (2 cores).\n"
    write_results(args.stem, md, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
