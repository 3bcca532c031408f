"""The train / val / test datasets of a ``data`` config node (:class:`DataConfig`), and the check
that they fit a model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import Dataset, Subset

from nlos_learn.data import BasisStream, CorpusDataset
from nlos_render.config import GLYPHS, ConfigError, plain
from nlos_render.corpus import SPLITS, split_codes


@dataclass
class DataInfo:
    spots: int  # L' spots per input (x has 3 L' channels)
    size: tuple[int, int]  # (H, W) px of the stacks
    cells: tuple[int, int]  # (rows, cols) of the target f
    source: str  # the corpus directory, or "stream: <nlos-generate overrides>"
    corpus_config: dict  # the corpus's resolved config (manifest / composed)


def generate_config(d: DictConfig) -> DictConfig:
    """The corpus config ``nlos-generate <d.generate>`` composes (validated)."""
    from nlos_render.corpus_config import compose

    return compose([*plain(d.generate), f"corpus.basis_cache='{d.basis_cache}'"])


def split_datasets(d: DictConfig) -> tuple[dict[str, Dataset], DataInfo]:
    """{"train", "val", "test"} datasets of ``(x, f)`` (paper layout) and what they hold."""
    if d.source == "corpus":
        parts = {
            s: CorpusDataset(d.corpus_dir, split=s, spots=d.spots, clean=d.clean) for s in SPLITS
        }
        source, ccfg = str(d.corpus_dir), parts["train"].corpus.manifest["config"]
    else:
        gcfg = generate_config(d)
        stream = BasisStream(gcfg, spots=d.spots, clean=d.clean, basis_cache=d.basis_cache)
        c = gcfg.corpus
        classes = len(GLYPHS) if gcfg.target.kind == "glyph" else 0
        codes = split_codes(
            int(c.n), int(c.split.test), list(c.split.train_val), gcfg.seed, classes
        )
        parts = {
            s: Subset(stream, np.flatnonzero(codes == i).tolist()) for i, s in enumerate(SPLITS)
        }
        source = "stream: " + " ".join(plain(d.generate))
        ccfg = OmegaConf.to_container(gcfg, resolve=True)
    for split, limit in (("train", d.limit_train), ("val", d.limit_val)):
        if limit and limit < len(parts[split]):
            parts[split] = Subset(parts[split], range(int(limit)))
    if len(parts["train"]) == 0:
        raise ConfigError("data", source, "has no training samples")
    x, f = parts["train"][0]
    info = DataInfo(x.shape[0] // 3, tuple(x.shape[1:]), tuple(f.shape[1:]), source, ccfg)
    return parts, info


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
    if H % 2**model.depth or W % 2**model.depth:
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
