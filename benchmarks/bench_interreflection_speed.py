"""What every wall <-> board order costs (transport.orders=-1 against 0), side by side in one run:

1. one clean 32 px protocol stack (256 px binned 8x8, attainable scene) composed from the
   factors, on one thread: the three-bounce basis's factors (corpus.factor_tol=1e-6) and the
   radiosity factors (one solve of the lit nodes, then the same kernels), median of 5 rounds;
2. the trainer's loader over the stream (2 workers, batch 32, the fastest noise settings of
   bench_stream.py), each in a fresh process as nlos-train runs it.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_interreflection_speed.py   # ~3 min

Writes benchmarks/results/interreflection_speed.{md,json}.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import torch
from _common import quiet, table, write_results
from bench_stream import FASTEST, PROTOCOL, SMALL, VARIANTS, _in_fresh_process, _loader_rate

ORDERS = {"three bounces (orders 0)": 0, "every order (orders -1)": -1}


def compose_rates(rounds: int = 5, count: int = 200) -> list[dict]:
    from nlos_render.corpus.config import compose
    from nlos_render.corpus.sampler import Sampler

    torch.set_num_threads(1)
    samplers = {
        name: Sampler(
            compose([*PROTOCOL, *SMALL, "corpus.factor_tol=1e-6", f"transport.orders={k}"])
        )
        for name, k in ORDERS.items()
    }
    targets = [samplers[next(iter(ORDERS))].target_of(i)[1].reshape(-1) for i in range(count)]
    times = {name: [] for name in ORDERS}
    for _ in range(rounds):
        for name, s in samplers.items():
            t0 = time.perf_counter()
            for f in targets:
                s.factors.stack(f)
            times[name].append((time.perf_counter() - t0) / count)
    rows = []
    for name, s in samplers.items():
        ms = 1e3 * statistics.median(times[name])
        rows.append({"case": f"compose a 32 px stack, {name}", "value": ms, "unit": "ms, 1 thread"})
        rows[-1]["note"] = f"rank {s.factors.rank}"
        print(rows[-1], flush=True)
    return rows


def loader_rates(n: int = 3200) -> list[dict]:
    rows = []
    for name, k in ORDERS.items():
        over = [*SMALL, *VARIANTS[FASTEST], f"transport.orders={k}"]
        steady, with_start = _in_fresh_process(_loader_rate, over, n, 32)
        rows.append(
            {
                "case": f"trainer's loader over the stream, {name}",
                "value": steady,
                "unit": "samples/s, 2 workers",
                "note": f"{with_start:.0f}/s with the workers' start; noise: {FASTEST}",
            }
        )
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    quiet()
    rows = compose_rates() + loader_rates()
    md = (
        "# What every wall <-> board order costs\n\n"
        "`benchmarks/bench_interreflection_speed.py`, the attainable scene at the 32 px protocol "
        "(256 px binned 8x8), one run, side by side (2-core machine).\n\n"
        + table(rows, ["case", "value", "unit", "note"], {"value": "{:.2f}"})
    )
    write_results("interreflection_speed", md, {"rows": rows})


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
