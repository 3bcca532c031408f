"""A learned reconstructor on the light the scene sends: ``experiment=demo`` (the SubspaceMLP,
8 epochs of 1024 attainable-scene targets at the 32 px protocol) trained on three-bounce stacks
and on stacks with every wall <-> board order (``transport.orders=-1``, which agree with
Mitsuba's stock path tracer: bench_interreflection.py), each scored on test corpora of both
lights (the same targets and noise seeds), as ``nlos-eval corpus_dir=`` scores them: every
model sees the stacks in its own assumed scene's units.

    .venv/bin/python benchmarks/bench_light_learned.py      # ~8 min on 2 cores

Writes benchmarks/results/light_learned.{md,json}.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from _common import quiet, table, write_results

from nlos_learn.config import compose
from nlos_learn.evaluate import evaluate
from nlos_learn.train import train
from nlos_render.config.schema import REFERENCE_SETTINGS
from nlos_render.corpus.config import compose as compose_corpus
from nlos_render.corpus.writer import generate

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench" / "light_learned"
DEMO = [
    "corpus=units_paper",
    "scene=attainable",
    "corpus.n=1024",
    "corpus.split.test=64",
    "scene.camera.resolution=[32,32]",
    "scene.camera.binning=8",
    *REFERENCE_SETTINGS,  # as conf/experiment/demo.yaml
]
LIGHTS = {"three-bounce": 0, "every order": -1}
FMT = {"ssim": "{:.4f}", "psnr": "{:.2f}"}


def data_list(extra: list[str]) -> str:
    """``data.generate`` of the demo's data with ``extra`` overrides, as one Hydra value."""
    return "[" + ",".join(f'"{o}"' for o in [*DEMO, *extra]) + "]"


def train_demo(run: Path, extra: list[str], cache: Path) -> float:
    """Train ``experiment=demo`` on its data with ``extra`` overrides into ``run``; minutes."""
    cfg = compose(
        ["experiment=demo", f"data.generate={data_list(extra)}", f"data.basis_cache={cache}"]
    )
    t0 = time.perf_counter()
    train(cfg, run)
    return (time.perf_counter() - t0) / 60


def score_on(run: Path, corpus: Path, out: Path) -> dict:
    """nlos-eval's summary of the run's last checkpoint on the test split of ``corpus``."""
    over = [f"run_dir={run}", "checkpoint=last", "figure=0", f"corpus_dir={corpus}"]
    return evaluate(compose([*over, "metric_size=[256,256]", f"out_dir={out}"], "eval"))


def main() -> None:
    quiet()
    shutil.rmtree(WORK, ignore_errors=True)
    cache = WORK / "basis"
    corpora = {}
    for light, k in LIGHTS.items():
        corpora[light] = WORK / f"test-{k}"
        cfg = compose_corpus([*DEMO, f"transport.orders={k}", f"corpus.basis_cache={cache}"])
        generate(cfg, corpora[light])
    rows = []
    for trained, k in LIGHTS.items():
        run = WORK / f"run-{k}"
        train_demo(run, [f"transport.orders={k}"], cache)
        for tested, corpus in corpora.items():
            s = score_on(run, corpus, run / "eval" / str(tested))
            rows.append(
                {
                    "trained on": trained,
                    "tested on": tested,
                    "ssim": s["ssim_mean"],
                    "psnr": s["psnr_mean"],
                    "mismatch": ", ".join(f"{a}: {b}" for a, b in s["mismatch"].items()) or "-",
                }
            )
            print(rows[-1], flush=True)
    md = (
        "# A learned reconstructor on the light the scene sends\n\n"
        "`benchmarks/bench_light_learned.py`: `experiment=demo` (SubspaceMLP, 8 epochs, 1024 "
        "attainable-scene targets, 32 px protocol) trained on each light, scored on 64 test "
        "targets of each (the same targets and noise seeds).\n\n"
        + table(rows, ["trained on", "tested on", "ssim", "psnr", "mismatch"], FMT)
    )
    write_results("light_learned", md, {"rows": rows})


if __name__ == "__main__":
    main()
