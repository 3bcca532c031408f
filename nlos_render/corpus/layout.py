"""A corpus on disk: its arrays and shard files (:class:`Layout`), the manifest skeleton, and
the record of how samples are composed (background capture, basis, versions)."""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from nlos_render import io
from nlos_render.corpus.config import CALIBRATION_OFFSETS as OFFSETS
from nlos_render.corpus.config import config_hash, spread_of
from nlos_render.corpus.manifest import (
    DATA,
    FORMAT,
    FORMAT_VERSION,
    CorpusError,
    read_manifest,
)
from nlos_render.corpus.sampler import Sampler
from nlos_render.corpus.seeds import SPLITS, STREAM_BACKGROUND

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------
# layout on disk
@dataclass
class Layout:
    """Shapes and shard plan of a corpus config."""

    n: int
    shard_size: int
    stack: tuple[int, int, int]  # (L, H, W)
    cells: tuple[int, int]
    kind: str  # target kind

    @property
    def n_shards(self) -> int:
        return math.ceil(self.n / self.shard_size)

    def samples(self, shard: int) -> range:
        return range(shard * self.shard_size, min(self.n, (shard + 1) * self.shard_size))

    def arrays(self, cfg: DictConfig) -> dict[str, tuple[tuple, str]]:
        """name -> (per-sample shape, dtype) of the sharded per-sample arrays."""
        c = cfg.corpus
        out = {"f": (self.cells, "float32"), "y": (self.stack, str(c.dtype))}
        if c.store_clean:
            out["y_clean"] = (self.stack, str(c.dtype))
        out["noise_k"] = ((), "float64")
        if spread_of(cfg):  # the sample's calibration offsets, in OFFSETS order
            out["params/calibration"] = ((len(OFFSETS),), "float32")
        if self.kind == "units":
            out["params/n_units"] = ((), "int16")
        else:
            out.update(
                {
                    "params/glyph": ((), "uint8"),
                    "params/rotation": ((), "float32"),
                    "params/shift": ((2,), "float32"),
                    "params/height": ((), "float32"),
                }
            )
        return out


def layout_for(cfg: DictConfig) -> Layout:
    rows, cols = (int(v) for v in cfg.scene.target.cells)
    L = int(np.prod([int(v) for v in cfg.scene.scan.grid]))
    H, W = (int(v) for v in cfg.scene.camera.resolution)
    c = cfg.corpus
    return Layout(int(c.n), int(c.shard_size), (L, H, W), (rows, cols), str(cfg.target.kind))


def _chunk_keys(group, layout: Layout, cfg: DictConfig) -> dict:
    """The zarr metadata of each per-sample array of ``group``, whose ``encode_chunk_key``
    names its shard files (read once: a worker then never calls into zarr)."""
    return {name: group[name].metadata for name in layout.arrays(cfg)}


def _shard_files(keys: dict, layout: Layout, cfg: DictConfig, shard: int) -> list[str]:
    """Store-relative paths of shard ``shard``'s files, one per per-sample array (``keys``:
    :func:`_chunk_keys`)."""
    out = []
    for name, (shape, _) in layout.arrays(cfg).items():
        key = keys[name].encode_chunk_key((shard, *([0] * len(shape))))
        out.append(f"{DATA}/{name}/{key}")
    return out


# --------------------------------------------------------------------------------------------
# manifest
def manifest_base(
    cfg: DictConfig, sampler: Sampler, overrides, scale: float, reference_peak: float
) -> dict:
    """The manifest without shard checksums (also the zarr root attributes)."""
    layout = layout_for(cfg)
    sc = sampler.scene
    m = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "name": str(cfg.corpus.name),
        "n": layout.n,
        "shard_size": layout.shard_size,
        "n_shards": layout.n_shards,
        "arrays": {
            name: {"shape": [layout.n, *shape], "dtype": dt}
            for name, (shape, dt) in layout.arrays(cfg).items()
        }
        | {"seed": {"shape": [layout.n], "dtype": "uint64"}}
        | {"split": {"shape": [layout.n], "dtype": "uint8"}},
        "units": {
            "y": "W m^-2 sr^-1 x scale (stored = radiance x scale)",
            "f": "cell value in [0, 1] (reflectance = scene.target.albedo x f)",
            "noise_k": "e- per W m^-2 sr^-1",
            "length": "m",
        },
        "normalisation": {
            "scale": scale,
            "reference_peak": reference_peak,
            "reference": "max of the all-cells-on stack before noise, W m^-2 sr^-1",
        },
        "stack": {
            "layout": "(L, H, W): spot l in the order of laser.spots; row 0 at the top",
            "spots": sc.spots.tolist(),
            "spot_grid": sc.spot_grid.tolist(),
            "scan_order": str(cfg.scene.scan.order),
        },
        "geometry": sc.to_meta(),  # as in nlos-render's meta.json: pixels, cells, wall, ...
        "composition": _composition(sampler),
        "seeds": {
            "seed": int(cfg.seed),
            "sample_seed": "numpy.random.SeedSequence([seed, 2, i]).generate_state(1, uint64)[0]",
            "target": "numpy.random.default_rng([sample_seed, 0])",
            "noise": "numpy.random.default_rng([sample_seed, 1])",
            "split": "numpy.random.default_rng([seed, 3]).permutation(n); glyph corpora take "
            "the test samples round-robin over the glyphs (nlos_render.corpus.seeds.split_codes)",
            "regenerate": "nlos_render.corpus.regenerate(corpus_dir, i)",
        },
        "split": {
            "codes": {name: i for i, name in enumerate(SPLITS)},
            "test": int(cfg.corpus.split.test),
            "train_val": list(cfg.corpus.split.train_val),
        },
        "config": OmegaConf.to_container(cfg, resolve=True),
        "config_hash": config_hash(cfg),
        "config_hash_of": "sha256 of the canonical JSON of the config without execution keys",
        "overrides": list(overrides),
        "versions": io.versions() | _more_versions(),
        "git": io.git_state(),
    }
    if sampler.once is not None:
        model, captured = sampler.once
        m["background_capture"] = {
            "mode": "once",
            "noise_k": float(model.k),
            "calibration": f"k gives the clean stacks of the first "
            f"{min(cfg.noise.calibration_stacks, cfg.corpus.n)} samples an average SNR of "
            "noise.snr_db "
            "(null: the camera's physical k)",
        }
        if captured is not None:  # background_subtraction=captured
            m["background_capture"] |= {
                "noise": f"numpy.random.default_rng([seed, {STREAM_BACKGROUND}])",
                "sha256": capture_digest(captured),
                "sha256_of": "the capture's float64 radiance (L, H, W), C order",
                "mean": float(np.mean(captured)),
            }
    if cfg.transport.kind == "mitsuba":
        meta = sampler.transport.to_meta()
        m["mitsuba"] = {
            "variant": meta.get("variant"),
            "spp": int(cfg.render.spp),
            "sampler": str(cfg.render.sampler),
            "estimator": str(cfg.transport.estimator),
            "transport": meta,
        }
    return m


def capture_digest(captured: np.ndarray) -> str:
    """The manifest's sha256 of the corpus's background capture (L, H, W) float64, C order."""
    return hashlib.sha256(np.ascontiguousarray(captured, dtype=np.float64)).hexdigest()


def check_capture(sampler: Sampler, corpus_dir: Path) -> None:
    """Raise CorpusError unless ``sampler``'s background capture (if it has one) is the one the
    manifest of ``corpus_dir`` records (a worker's, drawn again from the corpus seed)."""
    if sampler.once is None or sampler.once[1] is None:
        return
    want = read_manifest(corpus_dir)["background_capture"]["sha256"]
    if capture_digest(sampler.once[1]) != want:
        raise CorpusError(f"{corpus_dir}: this process's background capture is not the manifest's")


def _composition(sampler: Sampler) -> dict:
    if sampler.factors is not None:
        return _basis_composition(sampler) | {
            "how": "linearity: the unit basis A (one stack per cell) computed once and factored, "
            "A_j = U_j V (corpus.factor_tol); y_clean = (sum over lit cells j, in index order, "
            "of f_j U_j, float64) V, in float32 (nlos_render/transport/basis_factors.py)",
            "factors": {
                k: v
                for k, v in sampler.basis_info["factors"].items()
                if k not in ("cached", "seconds")
            },
        }
    if sampler.compose == "basis":
        return _basis_composition(sampler)
    how = f"{sampler.cfg.transport.kind} transport per sample"
    if sampler.uses_mesh:
        how += (
            ": the posed foam-board glyph mesh (nlos_render.scene.meshes), f is its rasterisation"
        )
    return {"method": "render", "how": how}


def _basis_composition(sampler: Sampler) -> dict:
    return {
        "method": "basis",
        "how": "linearity: the unit basis A (one stack per cell) computed once; y_clean = "
        "sum over lit cells j, in index order, of f_j A_j (float32)",
        "basis_key": sampler.basis_info.get("key"),
        "basis_sha256": sampler.basis_info.get("sha256"),
        "basis_key_of": "sha256 of the scene (less camera noise settings; less the occluder "
        "for the closed form) and transport config (path traced: also spp, sampler, seed)",
        "basis_transport": sampler.cfg.transport.kind,
    }


def _more_versions() -> dict:
    from importlib import metadata

    out = {}
    for name in ("zarr", "numcodecs", "crc32c", "blake3"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out
