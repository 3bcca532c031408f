"""``nlos-generate``: generate (or resume) a synthetic corpus (Hydra app; ``-m`` sweeps).

The run directory is a function of the command line, so the same command resumes the same
corpus (``<run dir>/corpus/``). ``corpus.job=range(0,K)`` with a launcher (``hydra/launcher=
joblib`` locally, ``hydra/launcher=slurm`` on a cluster) spreads shards over processes that all
write into that one corpus. Values are validated before Hydra writes anything (a callback); a
bad value, or an existing corpus of another config, prints one line and exits 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from nlos_render.cli import ValidatingCallback, fail
from nlos_render.config import ConfigError, without_hydra
from nlos_render.corpus.config import (
    CONF_DIR,
    EXECUTION_KEYS,
    register_generate_configs,
    validate_generate,
)
from nlos_render.corpus.manifest import CorpusError
from nlos_render.errors import leaves
from nlos_render.progress import configure

CORPUS = "corpus"  # the corpus directory inside a run directory


def _dirname(override_dirname: str) -> str:
    return override_dirname or "default"


def _hydra_subdir(job) -> str:
    """Hydra's record per shard job (``.hydra/job-3``), so parallel jobs never share a file."""
    return ".hydra" if job is None else f".hydra/job-{job}"


OmegaConf.register_new_resolver("nlos_dirname", _dirname, replace=True)
OmegaConf.register_new_resolver("nlos_hydra_subdir", _hydra_subdir, replace=True)


def _check_existing(config: DictConfig, run_dir: str) -> None:
    from nlos_render.corpus.manifest import MANIFEST, check_matches

    corpus_dir = Path(run_dir) / CORPUS
    if (corpus_dir / MANIFEST).exists():
        check_matches(corpus_dir, without_hydra(config))


class ValidateGenerate(ValidatingCallback):
    """Validate the composed config, and that an existing corpus in the run directory is of
    this config, before anything is written."""

    app = "nlos-generate"
    other = "corpus"
    errors = (ConfigError, CorpusError)

    def check(self, task: DictConfig, config: DictConfig, run_dir: str) -> None:
        validate_generate(task)
        _check_existing(config, run_dir)


class SweepSummary(Callback):
    """After a multirun: ``<sweep dir>/summary.json`` listing every corpus under the sweep
    directory (path, overrides, size, completeness) and the config keys that vary."""

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        write_summary(Path(config.hydra.sweep.dir))


def write_summary(sweep_dir: Path) -> dict:
    from nlos_render import io
    from nlos_render.corpus.manifest import MANIFEST, MARKERS, SHARDS

    corpora, configs = [], {}
    for manifest_path in sorted(sweep_dir.glob(f"**/{CORPUS}/{MANIFEST}")):
        m = json.loads(manifest_path.read_text())
        corpus_dir = manifest_path.parent
        rel = str(corpus_dir.relative_to(sweep_dir))
        configs[rel] = m["config"]
        corpora.append(
            {
                "path": rel,
                "name": m["name"],
                "overrides": m.get("overrides", []),
                "n": m["n"],
                "y": m["arrays"]["y"],
                "complete": bool(m.get("complete")),
                "shards_done": len(list((corpus_dir / SHARDS).glob(MARKERS))),
                "n_shards": m["n_shards"],
                "bytes": m.get("total_bytes"),
                "config_hash": m["config_hash"],
            }
        )
    flat = {rel: _flatten(c) for rel, c in configs.items()}
    keys = sorted({k for f in flat.values() for k in f})
    varying = [k for k in keys if len({json.dumps(f.get(k)) for f in flat.values()}) > 1]
    for entry in corpora:
        entry["values"] = {k: flat[entry["path"]].get(k) for k in varying}
    summary = {"sweep_dir": str(sweep_dir), "varying_keys": varying, "corpora": corpora}
    io.write_json(sweep_dir / "summary.json", summary)
    return summary


def _flatten(node) -> dict:
    """The config's leaves without its execution keys."""
    return {k: v for k, v in leaves(node).items() if k not in EXECUTION_KEYS}


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="generate")
def app(cfg: DictConfig) -> None:
    from nlos_render.corpus.memory import keep_freed_memory
    from nlos_render.corpus.writer import generate

    keep_freed_memory()  # each shard's buffers reuse the last shard's pages
    hc = HydraConfig.get()
    outdir = Path(hc.runtime.output_dir)
    overrides = [o for o in hc.overrides.task if o.split("=", 1)[0] not in EXECUTION_KEYS]
    task = without_hydra(cfg)
    configure(task.progress)
    try:
        report = generate(task, outdir / CORPUS, overrides=overrides)
    except (ConfigError, CorpusError) as err:
        fail("nlos-generate", err, str(outdir), "corpus")
    c = task.corpus
    state = "complete" if report.complete else "incomplete (other shards pending)"
    print(
        f"nlos-generate: {c.name}: {c.n} samples in shards of {c.shard_size}, y {c.dtype}, "
        f"composition {report.composition}"
        + (
            f" (basis {'from cache' if report.basis_cached else 'computed'})"
            if report.composition == "basis"
            else ""
        )
    )
    print(
        f"  shards: {len(report.written)} written, {len(report.skipped)} already done, "
        f"{len(report.repaired)} repaired; {report.seconds:.2f} s; corpus {state}"
    )
    print(f"  corpus: {outdir / CORPUS}")


def main() -> None:
    register_generate_configs()
    app()


if __name__ == "__main__":
    main()
