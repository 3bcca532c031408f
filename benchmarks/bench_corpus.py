"""Benchmark of corpus generation and loading for the paper's unit corpus (25 x 256 x 256).

    .venv/bin/python benchmarks/bench_corpus.py              # 256-sample subset (~4 min, 2 cores)
    .venv/bin/python benchmarks/bench_corpus.py --n 10000    # the whole corpus, if disk allows

Runs the real command, ``nlos-generate corpus=units_paper corpus.n=<n> ...``, once in one
process and once as shard jobs through the joblib launcher (2 processes), for float16 and
float32 stacks; the first n samples of a subset are bytewise those of the full corpus (sample
i depends only on the seed and i). Times are wall clock including process start-up and the
basis (computed once into a fresh cache by an untimed warm-up run, as a real sweep would
reuse it); 10^4-sample figures are extrapolated linearly from the subset and say so.
Then: DataLoader throughput over the float16 corpus (paper layout, 75 channels), and the
on-the-fly stream (composed from the basis, nothing materialised), with and without noise.
Prints markdown tables and writes benchmarks/results/corpus.{md,json}.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from nlos_render import io
from nlos_render.config.schema import THREE_BOUNCE

RESULTS = Path(__file__).resolve().parent / "results"
PAPER_N = 10_000


def _du(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def _cli(*args: str) -> float:
    env = {**os.environ, "HYDRA_FULL_ERROR": "1"}
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "nlos_render.cli.generate", *args],
        capture_output=True,
        text=True,
        env=env,
    )
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    return time.perf_counter() - t0


def _corpus_args(n: int, dtype: str, cache: Path, extra=()) -> list[str]:
    return [
        "corpus=units_paper",
        f"corpus.n={n}",
        f"corpus.dtype={dtype}",
        f"corpus.split.test={max(1, n // 25)}",
        f"corpus.basis_cache={cache}",
        THREE_BOUNCE,  # the recorded speeds (every order: bench_interreflection_speed.py)
        *extra,
    ]


def generation(n: int, work: Path, jobs: int) -> list[dict]:
    rows = []
    cache = work / "basis"
    from nlos_render.corpus.basis import basis_columns
    from nlos_render.corpus.config import compose

    cfg = compose(_corpus_args(8, "float16", cache))
    t0 = time.perf_counter()
    basis_columns(cfg, cache)
    basis_s = time.perf_counter() - t0
    rows.append({"case": "basis (once per geometry, cached)", "seconds": round(basis_s, 2)})
    for dtype in ("float16", "float32"):
        for mode in ("1 process", f"{jobs} shard jobs (joblib)"):
            out = work / f"{dtype}-{mode.split()[0]}"
            shutil.rmtree(out, ignore_errors=True)
            args = _corpus_args(n, dtype, cache)
            if mode == "1 process":
                seconds = _cli(*args, f"hydra.run.dir={out}")
                corpus_dir = out / "corpus"
            else:
                shards = -(-n // 64)
                per_job = -(-shards // jobs)
                seconds = _cli(
                    "-m",
                    *args,
                    f"corpus.job=range(0,{-(-shards // per_job)})",
                    f"corpus.shards_per_job={per_job}",
                    "hydra/launcher=joblib",
                    f"hydra.launcher.n_jobs={jobs}",
                    f"hydra.sweep.dir={out}",
                )
                corpus_dir = next(out.glob("*/corpus"))
            size = _du(corpus_dir)
            rows.append(
                {
                    "case": f"generate {dtype}, {mode}",
                    "n": n,
                    "seconds": round(seconds, 1),
                    "samples_per_s": round(n / seconds, 2),
                    "disk_mb": round(size / 1e6, 1),
                    "extrapolated_1e4_min": round(PAPER_N / (n / seconds) / 60, 1),
                    "extrapolated_1e4_gb": round(size / n * PAPER_N / 1e9, 1),
                }
            )
            print(rows[-1], flush=True)
            if dtype == "float16" and mode != "1 process":
                keep = corpus_dir  # read back by the loading benchmark
            else:
                shutil.rmtree(out, ignore_errors=True)
    # the noise-free composition alone: what linearity costs per sample
    out = work / "clean"
    args = _corpus_args(n, "float16", cache, ["noise.enabled=false"])
    seconds = _cli(*args, f"hydra.run.dir={out}")
    rows.append(
        {
            "case": "generate float16 without noise (A f only), 1 process",
            "n": n,
            "seconds": round(seconds, 1),
            "samples_per_s": round(n / seconds, 2),
            "disk_mb": round(_du(out / "corpus") / 1e6, 1),
            "extrapolated_1e4_min": round(PAPER_N / (n / seconds) / 60, 1),
        }
    )
    shutil.rmtree(out, ignore_errors=True)
    return rows, keep, cache


def loading(corpus_dir: Path, cache: Path, workers: int) -> list[dict]:
    import torch
    from torch.utils.data import DataLoader

    from nlos_learn.data import BasisStream, CorpusDataset

    torch.set_num_threads(1)
    rows = []
    ds = CorpusDataset(corpus_dir, split=None)
    for nw in (0, workers):
        loader = DataLoader(ds, batch_size=8, num_workers=nw)
        t0 = time.perf_counter()
        count = sum(len(x) for x, _ in loader)
        s = time.perf_counter() - t0
        rows.append(
            {
                "case": f"CorpusDataset float16 -> (75, 256, 256), {nw} workers",
                "n": count,
                "seconds": round(s, 2),
                "samples_per_s": round(count / s, 1),
            }
        )
        print(rows[-1], flush=True)
    for noise, count in ((True, 16 * workers), (False, 64 * workers)):
        over = {} if noise else {"noise": {"enabled": False}}
        stream = BasisStream.from_corpus(corpus_dir, basis_cache=cache)
        if over:
            from omegaconf import OmegaConf

            stream = BasisStream(OmegaConf.merge(stream.cfg, over), basis_cache=cache)
        loader = DataLoader(
            torch.utils.data.Subset(stream, range(count)), batch_size=8, num_workers=workers
        )
        t0 = time.perf_counter()
        got = sum(len(x) for x, _ in loader)
        s = time.perf_counter() - t0
        rows.append(
            {
                "case": f"BasisStream on the fly, noise {'on' if noise else 'off'}, "
                f"{workers} workers",
                "n": got,
                "seconds": round(s, 2),
                "samples_per_s": round(got / s, 1),
            }
        )
        print(rows[-1], flush=True)
    return rows


def table(rows: list[dict]) -> str:
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        out.append("| " + " | ".join(str(r.get(k, "")) for k in keys) + " |")
    return "\n".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=256, help="samples (subset of the 10^4 corpus)")
    p.add_argument("--jobs", type=int, default=2, help="shard jobs / DataLoader workers")
    p.add_argument("--work", default="/tmp/nlos-bench-corpus", help="scratch directory")
    args = p.parse_args()
    work = Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    free = shutil.disk_usage(work).free
    t0 = time.perf_counter()
    gen, keep, cache = generation(args.n, work, args.jobs)
    load = loading(keep, cache, args.jobs)
    machine = f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end"
    md = [
        "### Corpus generation, paper unit corpus (25 x 256 x 256, 8x8 units, SNR 15.76 dB)",
        "",
        f"Measured on a {args.n}-sample subset of the 10^4-sample corpus ({machine}); the "
        "10^4 columns are linear extrapolations, not measurements. Times are wall clock and "
        "include process start-up; the basis was computed once beforehand (cached).",
        "",
        table(gen),
        "",
        "### Loading (the float16 subset; freshly written, so from the page cache)",
        "",
        table(load),
        "",
        f"Free disk at the start: {free / 1e9:.0f} GB. Benchmark wall time "
        f"{time.perf_counter() - t0:.0f} s.",
    ]
    text = "\n".join(md)
    print(text)
    with io.atomic_path(RESULTS / "corpus.md") as tmp:
        tmp.write_text(text + "\n")
    result = {"n": args.n, "jobs": args.jobs, "machine": machine, "generation": gen}
    io.write_json(RESULTS / "corpus.json", result | {"loading": load, "versions": io.versions()})
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
