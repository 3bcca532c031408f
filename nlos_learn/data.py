"""torch Datasets over corpora: a materialised corpus on disk, or samples composed on the fly.

Item layout (``layout="paper"``, the paper's network input, Sec. 2.2.2): ``x`` is
(3 L', H, W) float32 where L' is the number of spots used and, for the k-th of them,

    x[3k]     the image of that spot, radiance / reference_peak (the all-cells-on stack's peak
              before noise, so a fully lit board peaks near 1), computed in float32 as
              stored value x 1 / (scale x reference_peak)
    x[3k + 1] the spot's wall x coordinate, a constant plane, scaled to [-1, 1] over the scan
    x[3k + 2] the spot's wall y coordinate, likewise

(``layout="stack"``: just the (L', H, W) images.) ``f`` is the target, (1, rows, cols) float32 in
[0, 1], row 0 at the top as seen from the camera. Spots are in the corpus's stack order
(``manifest["stack"]["spots"]``); ``spots`` picks a subset: "all" (or "5x5"), "1" (the
grid's centre spot, the paper's position 13), "3x3" (rows and columns 0, mid, last of the
grid: the paper's positions 1, 3, 5, 11, 13, 15, 21, 23, 25), or explicit indices.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader, Dataset, Subset

from nlos_render.corpus.half import decode_half_into, round_trip_into
from nlos_render.corpus.manifest import CorpusError
from nlos_render.corpus.reader import Corpus
from nlos_render.corpus.sampler import Sampler, encode, storage_scale

LAYOUTS = ("paper", "stack")


def spot_subset(spot_grid, spots="all") -> np.ndarray:
    """Indices (into the stack order) of a spot subset; ``spot_grid`` (L, 2) grid (row, col)."""
    grid = np.asarray(spot_grid)
    if isinstance(spots, str):
        rows, cols = grid.max(axis=0) + 1
        if spots in ("all", f"{rows}x{cols}"):
            return np.arange(len(grid))
        picks = {
            "1": ({rows // 2}, {cols // 2}),
            "3x3": ({0, rows // 2, rows - 1}, {0, cols // 2, cols - 1}),
        }
        if spots not in picks:
            raise ValueError(f"spots={spots!r}: choose 'all', '1', '3x3' or a list of indices")
        r_set, c_set = picks[spots]
        return np.array([i for i, (r, c) in enumerate(grid) if r in r_set and c in c_set])
    idx = np.asarray(spots, dtype=int).reshape(-1)
    if idx.size == 0 or idx.min() < 0 or idx.max() >= len(grid):
        raise ValueError(f"spots={list(idx)}: indices must lie in [0, {len(grid) - 1}]")
    return idx


class _Layout:
    """Turns a stored stack (L, H, W), radiance x ``scale``, into the item layout."""

    def __init__(self, spots_xy, spot_grid, reference_peak: float, scale: float, spots, layout):
        if layout not in LAYOUTS:
            raise ValueError(f"layout={layout!r}: choose one of {list(LAYOUTS)}")
        self.idx = spot_subset(spot_grid, spots)
        self.all = np.array_equal(self.idx, np.arange(len(spot_grid)))
        self.layout = layout
        self.factor = np.float32(1.0 / (float(reference_peak) * float(scale)))
        xy = np.asarray(spots_xy, dtype=np.float64)[:, :2]
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        half = np.where(hi > lo, (hi - lo) / 2, 1.0)
        self.coords = ((xy - (lo + hi) / 2) / half).astype(np.float32)[self.idx]  # (L', 2)

    def __call__(self, stored: np.ndarray) -> torch.Tensor:
        """x = stored x 1 / (scale x reference_peak) in one float32 pass, plus the planes
        (float16 stacks decoded compiled: nlos_render/corpus/half.py)."""
        out = self.empty(stored.shape[1:])
        dst = self.images(out)
        if stored.dtype == np.float16 and stored.flags.c_contiguous:
            for k, l in enumerate(self.idx):
                decode_half_into(stored[l], self.factor, dst[k])
        else:
            images = stored if self.all else stored[self.idx]
            np.multiply(images, self.factor, out=dst, dtype=np.float32)
        return self.finish(out)

    def empty(self, size) -> np.ndarray:
        """An item's array, its images unset: (L', 3, H, W) float32 with the coordinate
        planes (paper) or (L', H, W) (stack); ``size`` = (H, W)."""
        if self.layout == "stack":
            return np.empty((len(self.idx), *size), dtype=np.float32)
        out = np.empty((len(self.idx), 3, *size), dtype=np.float32)
        out[:, 1:] = self.coords[:, :, None, None]
        return out

    def images(self, out: np.ndarray) -> np.ndarray:
        """The (L', H, W) view of ``out`` (from :meth:`empty`) that holds the images."""
        return out if self.layout == "stack" else out[:, 0]

    @staticmethod
    def finish(out: np.ndarray) -> torch.Tensor:
        """x (3 L', H, W) or (L', H, W) of an array from :meth:`empty`, filled."""
        return torch.from_numpy(out.reshape(-1, *out.shape[-2:]))


class CorpusDataset(Dataset):
    """A materialised corpus (``nlos-generate``'s ``<run dir>/corpus``); item ``k`` is
    ``(x, f)`` of the k-th sample of ``split`` ("train", "val", "test" or None: all).
    The zarr store opens lazily in each DataLoader worker."""

    def __init__(
        self,
        corpus_dir,
        split: str | None = "train",
        spots="all",
        layout: str = "paper",
        clean: bool = False,
        check: str = "size",
    ):
        self.corpus = Corpus(corpus_dir, check=check)
        m = self.corpus.manifest
        if clean and "y_clean" not in m["arrays"]:
            raise ValueError(f"{corpus_dir}: holds no y_clean (corpus.store_clean=false)")
        self.clean = clean
        self.index = self.corpus.indices(split)
        self._f = None  # all targets, read once per process (N x rows x cols float32)
        st, norm = m["stack"], m["normalisation"]
        self.transform = _Layout(
            st["spots"], st["spot_grid"], norm["reference_peak"], norm["scale"], spots, layout
        )

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        i = int(self.index[k])
        if self._f is None:
            self._f = self.corpus.read_array("f")
        x = self.transform(self.corpus.read_array("y_clean" if self.clean else "y", i))
        return x, torch.from_numpy(self._f[i].copy())[None]

    def __getstate__(self):  # workers read the targets themselves
        return self.__dict__ | {"_f": None}


class BasisStream(Dataset):
    """Samples composed on the fly (nothing materialised): item ``i`` equals sample ``i`` of
    the corpus the same config would write (same seeds, the same dtype rounding), from the
    cached basis (or the transport per sample). ``n`` defaults to ``corpus.n``."""

    def __init__(
        self,
        cfg: DictConfig,
        n: int | None = None,
        spots="all",
        layout: str = "paper",
        clean: bool = False,
        basis_cache=None,
    ):
        self.cfg, self.n = cfg, int(cfg.corpus.n if n is None else n)
        self.spots, self.layout, self.clean, self.basis_cache = spots, layout, clean, basis_cache
        self._sampler, self._once = None, None
        self._build()

    @classmethod
    def from_corpus(cls, corpus_dir, **kw) -> BasisStream:
        """The stream of an existing corpus's config (its manifest)."""
        from nlos_render.corpus.manifest import read_manifest

        return cls(OmegaConf.create(read_manifest(corpus_dir)["config"]), **kw)

    def _build(self) -> None:
        # a DataLoader worker gets the corpus exposure (noise.background_capture=once) from
        # the parent instead of calibrating it again
        self._sampler = Sampler(self.cfg, self.basis_cache, once=self._once)
        self._once = self._sampler.exposure
        sc = self._sampler.scene
        self.reference_peak = self._sampler.reference_peak()
        self.dtype = str(self.cfg.corpus.dtype)
        self.scale = storage_scale(self.dtype, self.reference_peak)
        self.transform = _Layout(
            sc.spots, sc.spot_grid, self.reference_peak, self.scale, self.spots, self.layout
        )

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k != "_sampler"} | {"_sampler": None}

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        if self._sampler is None:  # in a DataLoader worker: memory-map the cached basis
            self._build()
        if self._sampler.one_pass and not self.clean:  # composed, captured, stored at once
            stored = np.empty(self._sampler.stack_shape, dtype=np.float16)
            f, _ = self._sampler.stored(int(i), self.scale, stored)
            return self.transform(stored), torch.from_numpy(f)[None]
        if self._sampler.by_image and not self.clean:
            return self._item_by_image(int(i))
        s = self._sampler.sample(int(i))
        return self._item(s.y_clean if self.clean else s.y, s.f)

    def _item_by_image(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``self[i]`` made image by image (:meth:`Sampler.noisy_images`): the same bytes,
        each image composed, captured, stored and laid out while it is in cache."""
        f, _, images = self._sampler.noisy_images(i)
        t = self.transform
        slot = {int(l): k for k, l in enumerate(t.idx)}
        out = t.empty(self._sampler.stack_shape[1:])
        dst = t.images(out)
        scaled = np.empty(self._sampler.stack_shape[1:], dtype=np.float32)
        for l, y in enumerate(images):
            if l in slot:
                np.multiply(y, np.float32(self.scale), out=scaled)
                self._stored_into(scaled, dst[slot[l]])
        return t.finish(out), torch.from_numpy(f)[None]

    def _stored_into(self, scaled: np.ndarray, dst: np.ndarray) -> None:
        """dst = the stored value of ``scaled`` (radiance x scale, float32) x the layout's
        factor, as :meth:`_item` gets it through :func:`encode` (float16: compiled)."""
        if self.dtype != "float16":
            np.multiply(encode(scaled, self.dtype, 1.0), self.transform.factor, out=dst)
        elif round_trip_into(scaled.reshape(-1), self.transform.factor, dst.reshape(-1)):
            raise CorpusError(
                f"a stack overflows float16 at scale {self.scale:g}; use corpus.dtype=float32"
            )

    def _item(self, y: np.ndarray, f: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        stored = encode(y, self.dtype, self.scale)
        return self.transform(stored), torch.from_numpy(np.asarray(f, dtype=np.float32))[None]

    def item(self, f: np.ndarray, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(x, f) for a given target f (rows, cols) in [0, 1] (a hand-made one, e.g. the paper's
        F and T), its noise drawn from ``seed`` as a corpus sample's would be."""
        if self._sampler is None:
            self._build()
        y_clean = self._sampler.stack(np.asarray(f, dtype=np.float64))
        y = y_clean if self.clean else self._sampler.capture(y_clean, int(seed))[0]
        return self._item(y, f)


# --------------------------------------------------------------------------------------------
# the trainer's loader: the constant coordinate planes put back in the main process
def without_planes(dataset: Dataset) -> tuple[Dataset, torch.Tensor | None]:
    """A view of a paper-layout ``dataset`` (a CorpusDataset or BasisStream, through any
    Subsets) whose items are its stack layout, and the planes' values (L', 2) float32 that
    :func:`with_planes` puts back; ``(dataset, None)`` for any other dataset."""
    chain, base = [], dataset
    while isinstance(base, Subset):
        chain.append(base.indices)
        base = base.dataset
    if not isinstance(base, (CorpusDataset, BasisStream)) or base.transform.layout != "paper":
        return dataset, None
    lean = copy.copy(base)
    lean.transform = copy.copy(base.transform)
    lean.transform.layout = "stack"
    if isinstance(lean, BasisStream):
        lean.layout = "stack"  # a worker rebuilds the transform from it
    for indices in reversed(chain):
        lean = Subset(lean, indices)
    return lean, torch.from_numpy(base.transform.coords)


def with_planes(x: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
    """(B, L', H, W) images -> the paper layout (B, 3 L', H, W): each image followed by its
    spot's x and y planes (``coords`` (L', 2)), the values the dataset's items hold."""
    B, L, H, W = x.shape
    out = x.new_empty((B, L, 3, H, W))
    out[:, :, 0] = x
    out[:, :, 1:] = coords.to(x.dtype)[None, :, :, None, None]
    return out.view(B, 3 * L, H, W)


class PaperLoader:
    """A DataLoader over ``dataset``'s items, paper layout, whose workers make and send only
    the images: the constant planes (two thirds of each item) are put back in the main
    process (:func:`with_planes`), the same values. ``kw``: DataLoader's arguments."""

    def __init__(self, dataset: Dataset, **kw):
        lean, self.coords = without_planes(dataset)
        self.loader = DataLoader(lean, **kw)

    @property
    def dataset(self) -> Dataset:
        return self.loader.dataset

    def __len__(self) -> int:
        return len(self.loader)

    def __iter__(self):
        for x, f in self.loader:
            yield (x if self.coords is None else with_planes(x, self.coords)), f
