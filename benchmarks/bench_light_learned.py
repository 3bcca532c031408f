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
from pathlib import Path

from _common import quiet, table, write_results

from nlos_learn.config import compose
from nlos_learn.evaluate import evaluate
from nlos_learn.train import train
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
]
LIGHTS = {"three-bounce": 0, "every order": -1}
FMT = {"ssim": "{:.4f}", "psnr": "{:.2f}"}


def data_list(orders: int) -> str:
    return "[" + ",".join(f'"{o}"' for o in [*DEMO, f"transport.orders={orders}"]) + "]"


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
        cfg = compose(
            ["experiment=demo", f"data.generate={data_list(k)}", f"data.basis_cache={cache}"]
        )
        train(cfg, run)
        for tested, corpus in corpora.items():
            over = [f"run_dir={run}", "checkpoint=last", "figure=0", f"corpus_dir={corpus}"]
            over += ["metric_size=[256,256]", f"out_dir={run / 'eval' / str(tested)}"]
            s = evaluate(compose(over, config_name="eval"))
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
