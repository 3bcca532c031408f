"""The noise samplers side by side, and the stream against the trainer's pace (issue: corpora at
disk speed). Everything in one run, interleaved, so the ratios hold on a noisy machine.

    .venv/bin/python benchmarks/bench_stream.py            # ~15 min on 2 cores
    .venv/bin/python benchmarks/bench_stream.py --n 64     # generation on fewer samples

Sections:
1. one stream sample (``BasisStream[i]``, paper layout, noise on) per second on one process,
   ``noise.sampler=exact`` vs ``fast`` (and ``vector``, fast's law by the vectorised float32
   kernel, with the fastest settings, which are the defaults), each with a background capture
   per sample (the old default) and once per corpus (``noise.background_capture=once``: one capture
   per sample, no per-sample calibration; with ``fast`` the stream goes image by image), at
   the 32 px protocol (binning 8) and at 256 px (median of 5 interleaved rounds);
2. the trainer's loader over the stream (``nlos_learn.data.PaperLoader``: a DataLoader whose
   workers send the images only, the coordinate planes put back in the main process; batch 32,
   2 workers, the best_cpu settings; each row in a fresh process, as nlos-train runs it) against
   what the trainer consumes: samples/s of one Adam step of the CPU UNet (with and without the
   lmmse front) on ready batches, 2 threads; then at 256 px units_paper's DataLoader (batch 4,
   2 workers) beside DataLoaders over ready items (their own cost: whole paper-layout items,
   and images with the planes put back) and the paper UNet's Adam step;
3. ``nlos-generate corpus=units_paper corpus.n=<n> corpus.workers=2`` at 256 px, float16, per
   sampler, against writing the same number of bytes with a plain ``write`` + ``fsync`` on the
   same disk, buffered and with O_DIRECT (as nlos-generate writes its shards), each timed in
   the same run just before and just after, the fastest of the four counted: the ratio the
   issue's goal is stated in (the fastest settings also with ``corpus.checksum=blake3``, and
   the defaults with no flags, which are those);
4. ``nlos-generate`` of 10^4 samples at the 32 px protocol, the old defaults against fast + once,
   the fastest settings with ``fast`` and with ``vector``, and the defaults.

Writes benchmarks/results/stream.{md,json}.
"""

from __future__ import annotations

import argparse
import mmap
import os
import shutil
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from _common import quiet, table, write_results
from bench_corpus import _cli, _du
from torch.utils.data import DataLoader, Dataset, Subset

from nlos_learn.data import PaperLoader
from nlos_render.config.schema import THREE_BOUNCE

PROTOCOL = [
    "corpus=units_paper",
    "scene=attainable",
    "corpus.n=24000",
    "corpus.split.test=400",
    "corpus.split.train_val=[19,1]",
    THREE_BOUNCE,  # the recorded rates (every order: bench_interreflection_speed.py)
]
SMALL = ["scene.camera.resolution=[32,32]", "scene.camera.binning=8"]
# noise variants: label -> overrides (the first is the reference of vs_exact), each spelled
# out in full: the defaults are the last one (DEFAULTS)
PER_SAMPLE = [
    "noise.exact_below=3",
    "noise.background_capture=per_sample",
    "corpus.factor_tol=null",
]
ONCE = ["noise.exact_below=3", "noise.background_capture=once", "corpus.factor_tol=null"]
SHA = ["corpus.checksum=sha256"]
VARIANTS = {
    "exact": ["noise.sampler=exact", *PER_SAMPLE, *SHA],  # the defaults before 2026-12-20
    "fast": ["noise.sampler=fast", *PER_SAMPLE, *SHA],
    "exact, background once": ["noise.sampler=exact", *ONCE, *SHA],
    "fast, background once": ["noise.sampler=fast", *ONCE, *SHA],
    # and y_clean from the basis's factors (corpus.factor_tol, transport/basis_factors.py),
    # the Cornish-Fisher branch from 1 e- (at the camera's 2 e- read noise within 8.3e-5)
    "fast from 1 e-, once, factored": [
        "noise.sampler=fast",
        "noise.exact_below=1",
        "noise.background_capture=once",
        "corpus.factor_tol=1e-6",
        *SHA,
    ],
    # the same law by the vectorised float32 kernel (nlos_render/camera/vector_capture.py)
    "vector from 1 e-, once, factored": [
        "noise.sampler=vector",
        "noise.exact_below=1",
        "noise.background_capture=once",
        "corpus.factor_tol=1e-6",
        *SHA,
    ],
}
FAST_FASTEST = "fast from 1 e-, once, factored"
FASTEST = "vector from 1 e-, once, factored"
# and the shard files' checksums by blake3 instead of sha256 (nlos_render/corpus/checksums.py)
BLAKE3_FASTEST = "vector from 1 e-, once, factored, blake3"
VARIANTS[BLAKE3_FASTEST] = [*VARIANTS[FASTEST][:-1], "corpus.checksum=blake3"]
# no flags at all: vector from 1 e-, once, factor_tol=auto (1e-6 here), blake3
DEFAULTS = "the defaults (no flags)"
VARIANTS[DEFAULTS] = []
# the 256 px DataLoader rows: the old defaults, and the samplers with one exposure
PAPER_VARIANTS = ("exact", "exact, background once", "fast, background once", FAST_FASTEST, FASTEST)
# 256 px generation
GENERATION_VARIANTS = (
    "exact",
    "fast",
    "fast, background once",
    FAST_FASTEST,
    FASTEST,
    BLAKE3_FASTEST,
    DEFAULTS,
)
GENERATION_COLS = [
    "case",
    "n",
    "seconds",
    "samples_per_s",
    "steady_per_s",
    "plain_write_s",
    "plain_write_before_after_s",  # buffered before / after, O_DIRECT before / after
    "ratio_to_disk",
    "steady_ratio_to_disk",
    "extrapolated_1e4_min",
]


def stream(extra: list[str]):
    from nlos_learn.data import BasisStream
    from nlos_render.corpus.config import compose

    return BasisStream(compose([*PROTOCOL, *extra]))


def per_sample(rounds: int = 5) -> list[dict]:
    """Section 1: one process, samples/s per sampler and size (interleaved rounds)."""
    torch.set_num_threads(1)
    rows = []
    for size, extra, count in (("32 px (binning 8)", SMALL, 400), ("256 px", [], 12)):
        streams = {k: stream([*extra, *v]) for k, v in VARIANTS.items()}
        for s in streams.values():
            s[0]  # warm: the basis memory-mapped, caches filled
        rates = {k: [] for k in VARIANTS}
        for r in range(rounds):
            for name, s in streams.items():
                t0 = time.perf_counter()
                for i in range(r * count, (r + 1) * count):
                    s[i]
                rates[name].append(count / (time.perf_counter() - t0))
        med = {k: statistics.median(v) for k, v in rates.items()}
        for name in VARIANTS:
            rows.append(
                {
                    "case": f"stream sample, {size}, {name}, 1 process",
                    "samples_per_s": round(med[name], 1),
                    "vs_exact": round(med[name] / med["exact"], 2),
                }
            )
            print(rows[-1], flush=True)
    return rows


def _in_fresh_process(fn, *args):
    """fn(*args) in a freshly spawned interpreter, as ``nlos-train`` runs its loader: forked
    from this process, the loader's workers would share (copy on write) the heap that the
    earlier sections left (one run measured 18 samples/s there against 59 alone)."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


def _as_nlos_train() -> None:
    """This process set up for a loader row: freed memory kept, as nlos-train keeps it, and
    one torch thread (the row trains nothing)."""
    from nlos_render.corpus.memory import keep_freed_memory

    keep_freed_memory()
    torch.set_num_threads(1)


def _loader_rate(overrides: list[str], n: int, batch: int) -> tuple[float, float]:
    """(steady, with the workers' start) samples/s of the trainer's loader over the stream
    (2 workers), set up as nlos-train sets it up."""
    quiet()
    _as_nlos_train()
    s = stream(overrides)
    return steady_rate(PaperLoader(Subset(s, range(n)), batch_size=batch, num_workers=2))


def _ready_rate(n: int, shape, planes: bool) -> tuple[float, float]:
    """The same DataLoader over ready items of ``shape`` (no work: its own transport); with
    ``planes``, images whose planes the main process puts back, as the trainer's loader."""
    from nlos_learn.data import with_planes

    _as_nlos_train()
    loader = DataLoader(_Ready(n, shape), batch_size=4, num_workers=2)
    if planes:
        coords = torch.zeros(shape[0], 2)
        loader = ((with_planes(x, coords), f) for x, f in loader)
    return steady_rate(loader)


def loader_vs_trainer(batches: int = 120) -> list[dict]:
    """Section 2: the trainer's loader over the stream (each row in a fresh process), and
    the trainer's own pace."""
    from nlos_learn.config import compose
    from nlos_learn.losses import MultiScaleLoss
    from nlos_learn.models.registry import build_model, fit_fronts
    from nlos_learn.models.unet import output_sizes, target_images

    rows = []
    for name, over in VARIANTS.items():
        steady, whole = _in_fresh_process(_loader_rate, [*SMALL, *over], 32 * batches, 32)
        rows.append(
            {
                "case": f"trainer's loader over the stream (batch 32, 2 workers), {name}",
                "samples_per_s": round(steady, 1),
                "with_worker_start": round(whole, 1),
            }
        )
        print(rows[-1], flush=True)
    rows += loader_256()
    torch.set_num_threads(2)
    s = stream(SMALL)
    items = [s[i] for i in range(256)]
    x = torch.stack([a for a, _ in items])
    f = torch.stack([b for _, b in items])
    from nlos_learn.datasets import sampler_matrix

    A = sampler_matrix(s._sampler)
    for front in ("none", "lmmse"):
        cfg = compose(["model=unet_cpu", f"model.front={front}"])
        model = build_model(cfg.model, x.shape[1], tuple(x.shape[2:]), (8, 8), A)
        if front != "none":
            fit_fronts(model, x, f)
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        loss_fn = MultiScaleLoss([0.6, 0.8, 1.0], [0.6, 0.8, 1.0], 0.05)
        sizes = output_sizes(tuple(x.shape[2:]))
        t0, seen = time.perf_counter(), 0
        for _ in range(3):
            for k in range(0, len(x), 32):
                loss = loss_fn(model(x[k : k + 32]), target_images(f[k : k + 32], sizes))
                opt.zero_grad()
                loss.backward()
                opt.step()
                seen += len(x[k : k + 32])
        rows.append(
            {
                "case": f"trainer's consumption: unet_cpu, front {front}, Adam steps "
                "(batch 32, 2 threads)",
                "samples_per_s": round(seen / (time.perf_counter() - t0), 1),
            }
        )
        print(rows[-1], flush=True)
    return rows


def steady_rate(loader, skip: int = 4) -> tuple[float, float]:
    """(samples/s after the first ``skip`` batches, samples/s including the workers' start)
    of one pass over ``loader``. The first rate may count the batches the workers had
    prefetched by then (2 x workers): a long pass keeps that bias small (<= 4% over 100)."""
    t0 = time.perf_counter()
    seen = total = 0
    for j, (x, _) in enumerate(loader):
        if j == skip:
            t1, seen = time.perf_counter(), 0
        seen += len(x)
        total += len(x)
    t2 = time.perf_counter()
    return seen / (t2 - t1), total / (t2 - t0)


class _Ready(Dataset):
    """Items of the stream's shape made without work: what the DataLoader itself costs."""

    def __init__(self, n: int, shape):
        self.n, self.shape = n, shape

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i):
        return torch.from_numpy(np.empty(self.shape, np.float32)), torch.zeros(1, 8, 8)


def loader_256(n: int = 400) -> list[dict]:
    """The 256 px stream through the trainer's loader at units_paper's settings (batch 4, 2
    workers; each row in a fresh process), beside DataLoaders over ready items (their own
    transport) and one Adam step of the paper's UNet at batch 4 on 2 threads (the trainer's
    pace on this machine)."""
    rows = []
    for name in PAPER_VARIANTS:
        steady, whole = _in_fresh_process(_loader_rate, VARIANTS[name], n, 4)
        rows.append(
            {
                "case": f"256 px: trainer's loader over the stream (batch 4, 2 workers), {name}",
                "samples_per_s": round(steady, 1),
                "with_worker_start": round(whole, 1),
            }
        )
        print(rows[-1], flush=True)
    ready = {
        "a DataLoader over ready (75, 256, 256) items (the paper layout sent whole)": (
            (75, 256, 256),
            False,
        ),
        "the trainer's loader's transport: ready (25, 256, 256) images, the planes put back": (
            (25, 256, 256),
            True,
        ),
    }
    for what, (shape, planes) in ready.items():
        steady, whole = _in_fresh_process(_ready_rate, n, shape, planes)
        rows.append(
            {
                "case": f"256 px: {what}",
                "samples_per_s": round(steady, 1),
                "with_worker_start": round(whole, 1),
            }
        )
        print(rows[-1], flush=True)
    from nlos_learn.config import compose
    from nlos_learn.losses import MultiScaleLoss
    from nlos_learn.models.registry import build_model
    from nlos_learn.models.unet import output_sizes, target_images

    torch.set_num_threads(2)
    cfg = compose(["model=unet_paper"])
    model = build_model(cfg.model, 75, (256, 256), (8, 8), None)
    opt = torch.optim.Adam(model.parameters(), lr=5e-5)
    loss_fn = MultiScaleLoss([0.6, 0.8, 1.0], [0.6, 0.8, 1.0], 0.05)
    x, f = torch.rand(4, 75, 256, 256), torch.rand(4, 1, 8, 8)
    sizes = output_sizes((256, 256))
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        loss = loss_fn(model(x), target_images(f, sizes))
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t0)
    rows.append(
        {
            "case": "256 px: trainer's consumption, unet_paper Adam steps (batch 4, 2 threads)",
            "samples_per_s": round(4 / statistics.median(times), 2),
            "with_worker_start": "",
        }
    )
    print(rows[-1], flush=True)
    torch.set_num_threads(1)
    return rows


def plain_write(nbytes: int, where: Path, direct: bool = False) -> float:
    """Seconds to write ``nbytes`` (in 64 MiB blocks) to a new file and fsync it; ``direct``:
    with O_DIRECT from a page-aligned block (as nlos-generate writes its shards), the last
    block rounded up to whole pages and the file cut to ``nbytes``."""
    block = mmap.mmap(-1, 64 << 20)  # page-aligned
    block.write(os.urandom(1 << 20) * 64)
    path = where / "plain.bin"
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | (os.O_DIRECT if direct else 0)
    t0 = time.perf_counter()
    fd = os.open(path, flags, 0o666)
    try:
        left = nbytes
        while left > 0:
            n = min(left, len(block))
            if direct:  # whole pages: the last block rounded up, then cut
                n = min(len(block), -(-n // mmap.PAGESIZE) * mmap.PAGESIZE)
            left -= os.write(fd, memoryview(block)[:n])
        if direct:
            os.ftruncate(fd, nbytes)
        os.fsync(fd)
    finally:
        os.close(fd)
    seconds = time.perf_counter() - t0
    path.unlink()
    return seconds


def plain_writes(nbytes: int, where: Path) -> dict[str, float]:
    """Seconds of :func:`plain_write` buffered and with O_DIRECT (one each)."""
    return {mode: plain_write(nbytes, where, mode == "direct") for mode in ("buffered", "direct")}


def shard_rate(corpus_dir: Path, workers: int) -> float:
    """Samples/s of a corpus's generation once its workers run: the samples of the shards
    done after the first ``workers`` (from the done-markers' times) over the time between."""
    from nlos_render.corpus.manifest import MARKERS, SHARDS, read_manifest

    times = sorted(p.stat().st_mtime for p in (corpus_dir / SHARDS).glob(MARKERS))
    size = int(read_manifest(corpus_dir)["config"]["corpus"]["shard_size"])
    return (len(times) - workers) * size / (times[-1] - times[workers - 1])


def generation(n: int, work: Path, variants=GENERATION_VARIANTS) -> list[dict]:
    """Section 3: generation per sampler, each beside a plain write of its bytes."""
    cache = work / "basis"
    rows = []
    common = [*PROTOCOL[:1], f"corpus.n={n}", f"corpus.split.test={max(1, n // 25)}"]
    common += ["corpus.dtype=float16", "corpus.workers=2", f"corpus.basis_cache={cache}"]
    warm = ["corpus.n=4", "corpus.split.test=1", f"corpus.basis_cache={cache}"]
    # the basis and its factors, cached, untimed
    _cli(PROTOCOL[0], *warm, "corpus.factor_tol=1e-6", f"hydra.run.dir={work / 'warm'}")
    stacks = n * 25 * 256 * 256 * 2  # the corpus's y bytes (its other arrays: < 0.1% more)
    for name in variants:
        out = work / "".join(c if c.isalnum() else "_" for c in name)
        # the plain write timed before and after the generation, the faster one counted: a
        # page this VM touches for the first time costs ~5-10 us, so whichever writes first
        # into fresh memory pays for the other (nlos_render/corpus/memory.py)
        before = plain_writes(stacks, work)
        seconds = _cli(*common, *VARIANTS[name], f"hydra.run.dir={out}")
        size = _du(out / "corpus")
        steady = shard_rate(out / "corpus", workers=2)
        shutil.rmtree(out, ignore_errors=True)  # a 10^4 corpus and its plain write: 66 GB
        after = plain_writes(size, work)
        disk = min(min(before.values()) * size / stacks, min(after.values()))
        start = seconds - n / steady  # start-up: imports, basis, calibration, workers
        rows.append(
            {
                "case": f"nlos-generate 256 px float16, corpus.workers=2, {name}",
                "n": n,
                "seconds": round(seconds, 1),
                "samples_per_s": round(n / seconds, 2),
                "steady_per_s": round(steady, 2),
                "plain_write_s": round(disk, 2),
                "plain_write_before_after_s": " / ".join(
                    f"{t[m]:.1f}" for m in ("buffered", "direct") for t in (before, after)
                ),
                "ratio_to_disk": round(seconds / disk, 1),
                "steady_ratio_to_disk": round(n / steady / disk, 1),
                "extrapolated_1e4_min": round((start + 10_000 / steady) / 60, 1),
            }
        )
        print(rows[-1], flush=True)
        shutil.rmtree(out, ignore_errors=True)
    return rows


def generation_32(n: int, work: Path) -> list[dict]:
    """Section 4: ``nlos-generate`` of the 32 px protocol's corpus (n samples, 2 workers),
    the old defaults against fast + once, the fastest settings and the defaults, the basis
    cached beforehand."""
    cache = work / "basis32"
    args = [*PROTOCOL, *SMALL, f"corpus.n={n}", f"corpus.split.test={min(400, n // 25)}"]
    args += ["corpus.workers=2", f"corpus.basis_cache={cache}"]
    _cli(
        *args[:1],
        *SMALL,
        "corpus.n=4",
        "corpus.split.test=1",
        "corpus.factor_tol=1e-6",
        f"corpus.basis_cache={cache}",
        f"hydra.run.dir={work / 'warm32'}",
    )
    rows = []
    for name in ("exact", "fast, background once", FAST_FASTEST, FASTEST, DEFAULTS):
        out = work / "g32"
        seconds = _cli(*args, *VARIANTS[name], f"hydra.run.dir={out}")
        rows.append(
            {
                "case": f"nlos-generate 32 px protocol, corpus.workers=2, {name}",
                "n": n,
                "seconds": round(seconds, 1),
                "samples_per_s": round(n / seconds, 1),
                "disk_mb": round(_du(out / "corpus") / 2**20, 1),
            }
        )
        print(rows[-1], flush=True)
        shutil.rmtree(out, ignore_errors=True)
    return rows


def loader_rounds(rounds: int, n: int = 400) -> list[dict]:
    """The 256 px loader rows of :func:`loader_256` for fast's and vector's fastest settings,
    alternating for ``rounds`` rounds: how much of a row's swing is this VM's and not the
    sampler's."""
    rows = []
    for r in range(rounds):
        for name in (FAST_FASTEST, FASTEST):
            steady, whole = _in_fresh_process(_loader_rate, VARIANTS[name], n, 4)
            rows.append(
                {
                    "round": r,
                    "case": f"256 px: trainer's loader (batch 4, 2 workers), {name}",
                    "samples_per_s": round(steady, 1),
                    "with_worker_start": round(whole, 1),
                }
            )
            print(rows[-1], flush=True)
    return rows


def machine() -> str:
    return f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=512, help="samples generated at 256 px per sampler")
    ap.add_argument("--work", default="/tmp/nlos-bench-stream", help="scratch directory")
    ap.add_argument(
        "--corpus-1e4",
        action="store_true",
        help="only the issue's goal itself: a 10^4-sample 256 px corpus (33 GB) by the fastest "
        "settings (noise.sampler=vector, blake3 checksums) spelled out and by the defaults "
        "(no flags), each beside a plain write of its bytes, into results/stream_1e4.{md,json} "
        "(~20 min)",
    )
    ap.add_argument(
        "--loader-rounds",
        type=int,
        default=0,
        help="only the 256 px trainer's-loader rows of fast's and vector's fastest settings, "
        "alternating, this many rounds (each row in a fresh process), into "
        "results/stream_loader.{md,json}",
    )
    args = ap.parse_args()
    quiet()
    work = Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    t0 = time.perf_counter()
    if args.loader_rounds:
        rows = loader_rounds(args.loader_rounds)
        md = f"# The 256 px trainer's loader, alternating rounds ({machine()})\n\n"
        md += table(rows, ["round", "case", "samples_per_s", "with_worker_start"], {})
        write_results("stream_loader", md, {"rows": rows, "machine": machine()})
        return
    if args.corpus_1e4:
        rows = generation(10_000, work, (BLAKE3_FASTEST, DEFAULTS))
        cols = GENERATION_COLS[:-1]  # measured, so nothing extrapolated
        md = f"# A 10^4-sample 256 px corpus against a plain write ({machine()})\n\n"
        md += table(rows, cols, {}) + f"\nBenchmark wall time {time.perf_counter() - t0:.0f} s.\n"
        write_results("stream_1e4", md, {"rows": rows, "machine": machine()})
        shutil.rmtree(work, ignore_errors=True)
        return
    sections = {
        "per_sample": per_sample(),
        "loader_vs_trainer": loader_vs_trainer(),
        "generation": generation(args.n, work),
        "generation_32": generation_32(10_000, work),
    }
    cols = {
        "per_sample": ["case", "samples_per_s", "vs_exact"],
        "loader_vs_trainer": ["case", "samples_per_s", "with_worker_start"],
        "generation_32": ["case", "n", "seconds", "samples_per_s", "disk_mb"],
        "generation": GENERATION_COLS,
    }
    titles = {
        "per_sample": "One stream sample, by noise sampler and background capture (median of 5 "
        "rounds)",
        "loader_vs_trainer": "The trainer's stream against the trainer's pace (32 px protocol, "
        "then 256 px; samples/s after the first 4 batches, and with the workers' start)",
        "generation": "Generation against a plain write of the same bytes, same disk, same run",
        "generation_32": "A 10^4-sample corpus at the 32 px protocol (the basis cached)",
    }
    md = [f"# Stream and sampler speed ({machine()}; `benchmarks/bench_stream.py`)"]
    for key, rows in sections.items():
        md += ["", f"## {titles[key]}", "", table(rows, cols[key], {})]
    md += ["", f"Benchmark wall time {time.perf_counter() - t0:.0f} s."]
    write_results("stream", "\n".join(md) + "\n", sections | {"machine": machine(), "n": args.n})
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
