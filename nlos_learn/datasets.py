"""The train / val / test datasets of a ``data`` config node (:class:`DataConfig`), and the check
that they fit a model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import Dataset, Subset

from nlos_learn.data import BasisStream, CorpusDataset, spot_subset
from nlos_render.config import GLYPHS, ConfigError, plain
from nlos_render.corpus.seeds import SPLITS, split_codes


@dataclass
class DataInfo:
    channels: int  # of x: 3 L', plus 1 with data.physics
    spots: int  # L' spots per input
    size: tuple[int, int]  # (H, W) px of the stacks
    cells: tuple[int, int]  # (rows, cols) of the target f
    source: str  # the corpus directory, or "stream: <nlos-generate overrides>"
    corpus_config: dict  # the corpus's resolved config (manifest / composed)
    reference_peak: float = 1.0  # W m^-2 sr^-1 that x's images are divided by


def generate_config(d: DictConfig) -> DictConfig:
    """The corpus config ``nlos-generate <d.generate>`` composes (validated)."""
    from nlos_render.corpus.config import compose

    return compose([*plain(d.generate), f"corpus.basis_cache='{d.basis_cache}'"])


def split_indices(corpus_cfg: DictConfig, split: str) -> np.ndarray:
    """Ascending sample indices of ``split`` ("train", "val", "test") of a corpus config
    (:func:`nlos_render.corpus.seeds.split_codes`; glyph corpora split every glyph alike)."""
    c = corpus_cfg.corpus
    classes = len(GLYPHS) if corpus_cfg.target.kind == "glyph" else 0
    codes = split_codes(
        int(c.n), int(c.split.test), list(c.split.train_val), int(corpus_cfg.seed), classes
    )
    return np.flatnonzero(codes == SPLITS.index(split))


def split_datasets(d: DictConfig) -> tuple[dict[str, Dataset], DataInfo]:
    """{"train", "val", "test"} datasets of ``(x, f)`` (paper layout) and what they hold."""
    if d.source == "corpus":
        parts = {
            s: CorpusDataset(d.corpus_dir, split=s, spots=d.spots, clean=d.clean) for s in SPLITS
        }
        manifest = parts["train"].corpus.manifest
        source, ccfg = str(d.corpus_dir), manifest["config"]
        peak = float(manifest["normalisation"]["reference_peak"])
    else:
        gcfg = generate_config(d)
        stream = BasisStream(gcfg, spots=d.spots, clean=d.clean, basis_cache=d.basis_cache)
        parts = {s: Subset(stream, split_indices(gcfg, s).tolist()) for s in SPLITS}
        source = "stream: " + " ".join(plain(d.generate))
        ccfg = OmegaConf.to_container(gcfg, resolve=True)
        peak = float(stream.reference_peak)
    for split, limit in (("train", d.limit_train), ("val", d.limit_val)):
        if limit and limit < len(parts[split]):
            parts[split] = Subset(parts[split], range(int(limit)))
    if len(parts["train"]) == 0:
        raise ConfigError("data", source, "has no training samples")
    if d.physics:
        A = analytic_matrix(ccfg, d.spots, d.basis_cache)
        cells = parts["train"][0][1].shape[1:]
        parts = {s: Backprojection(p, A, cells) for s, p in parts.items()}
    x, f = parts["train"][0]
    info = DataInfo(
        x.shape[0], x.shape[0] // 3, tuple(x.shape[1:]), tuple(f.shape[1:]), source, ccfg, peak
    )
    return parts, info


def analytic_matrix(corpus_config: dict, spots="all", basis_cache=None) -> np.ndarray:
    """A (L' H W, J) float64 of a basis-composed corpus config, scaled like the network input
    (radiance / reference peak), rows in the order of x's images (spot, row, col)."""
    from nlos_render.corpus.sampler import Sampler

    return sampler_matrix(Sampler(OmegaConf.create(corpus_config), basis_cache), spots)


def sampler_matrix(sampler, spots="all") -> np.ndarray:
    """:func:`analytic_matrix` of a built :class:`nlos_render.corpus.Sampler`."""
    if sampler.compose != "basis":
        raise ValueError("the analytic basis is needed (a corpus composed from it)")
    L, H, W = sampler.stack_shape
    cols = np.asarray(sampler._cols, dtype=np.float64)  # (J, L H W)
    idx = spot_subset(sampler.scene.spot_grid, spots)
    A = cols.T.reshape(L, H * W, -1)[idx].reshape(len(idx) * H * W, -1)
    return A / sampler.reference_peak()


class Backprojection(Dataset):
    """The physics-aware input: ``x`` plus one channel, g = A^T y / diag(A^T A) per cell (the
    value each cell would need to explain y alone, in f units), nearest-upsampled to (H, W);
    y = x's images, A from :func:`analytic_matrix`. x (3 L' + 1, H, W)."""

    def __init__(self, base: Dataset, A: np.ndarray, cells):
        self.base, self.cells = base, tuple(int(v) for v in cells)
        self.At = torch.from_numpy((A / (A * A).sum(axis=0)).T.astype(np.float32))  # (J, M)

    def __len__(self) -> int:
        return len(self.base)

    def __getitem__(self, k: int):
        from nlos_learn.models.unet import target_images

        x, f = self.base[k]
        y = x[0::3].reshape(-1)
        g = (self.At @ y).view(1, 1, *self.cells)
        return torch.cat([x, target_images(g, [tuple(x.shape[1:])])[0][0]]), f


def check_fits(model: DictConfig, info: DataInfo) -> None:
    """ConfigError (one line) when the data's stacks or spot count differ from what the model
    config says it is built for, or its size does not suit the UNet or the target grid."""
    H, W = info.size
    if model.resolution is not None and tuple(plain(model.resolution)) != (H, W):
        raise ConfigError(
            "model.resolution",
            plain(model.resolution),
            f"the data's stacks are {H}x{W} px ({info.source})",
        )
    if model.spots is not None and int(model.spots) != info.spots:
        raise ConfigError(
            "model.spots", int(model.spots), f"the data has {info.spots} spots ({info.source})"
        )
    from nlos_learn.models.unet import SUBSPACE

    if model.name != SUBSPACE and (H % 2**model.depth or W % 2**model.depth):
        raise ConfigError(
            "model.depth",
            int(model.depth),
            f"the data's {H}x{W} px stacks are not multiples of 2^depth",
        )
    rows, cols = info.cells
    if H % rows or W % cols:
        raise ConfigError(
            "data", info.source, f"{H}x{W} px is not a multiple of the target's {rows}x{cols} cells"
        )
