"""Every target of a test set from one path-traced render: ``cell_paths``'s paths, traced once
with every cell lit, reweighted per target (``render_targets``).

Each cell's BSDF is linear in its value f_j (rho_t f_j, and the Phong lobe's k_s f_j), and an
unlit cell is black, not absent: the scene's geometry, and so every path, is the same for every
f. A path that meets the cells j_1, ..., j_k (in order, repeats included) and then a spot
carries f_{j_1} ... f_{j_k} times its light with every cell lit. So the light of the paths
traced once with f = 1, each weighted by that product for target f, is an unbiased estimate of
what ``cell_paths`` renders for f, for every f at once. The tally keeps it in three parts,
accumulated over the samples of every pixel:

- one visit: S (J, P, L), the light per cell j: y += sum_j f_j S_j;
- two visits: D (J (J + 1) / 2, P, L), per unordered pair j <= k: y += sum f_j f_k D_jk;
- three or more: each sample's record, reweighted for every target as it is drawn (grouped by
  its first cell: only the targets that light it).

The cells are chosen without the target's values (every cell lit), so a target lit over a
fraction q of the board gets ~1/q as much variance from the paths chosen on the cells; the
render costs that once for every target of the set. It sends paths to the cells more often
than one target's render does, and chooses a cell by its form factor from the vertex as well
as by its area (SHARED_FRACTIONS, SHARED_CHOICE: ~1/6 of the variance in the attainable
scene). Its Monte Carlo errors are
shared across the set's targets (one set of paths), which a decoder scored per target does not
see but a set's mean over targets does. ``batches`` independent renders (their own seeds)
give the mean and, from their spread, each pixel's Monte Carlo variance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from nlos_render.mitsuba.cell_paths import FIRST_CELLS, FIRST_REST
from nlos_render.mitsuba.render import sample_passes
from nlos_render.mitsuba.transport import MitsubaTransport
from nlos_render.progress import Progress

MAX_PASS_BYTES = 2**28  # the JIT's sample values held per pass (~0.5 M samples at 25 spots)
# How a shared render samples the cells (cell_paths's FRACTIONS and "area" for one target's
# render): the cells' part's probabilities after a cell and before one (with every cell lit a
# path that has not met one gains little from the rest, the occluder's relay again; one that
# has splits its light about evenly between another cell and the occluder), and a cell chosen
# by its form factor from the vertex too. Measured (bench_shared_sampling.py, the attainable
# scene at depth 7, one batch's Monte Carlo variance per pixel): the fractions alone 0.64 of
# FRACTIONS's, with "seen" 0.17, in 0.75 of the batch's time
SHARED_FRACTIONS = (0.67, 0.9)
SHARED_CHOICE = "seen"
# raised whenever a change moves a shared render's samples for a seed (2: SHARED_FRACTIONS and
# SHARED_CHOICE), so that stored batches of an earlier one are not extended with these
TALLY_REVISION = 2


def max_visits(max_depth: int) -> int:
    """The most cell visits of a path of ``max_depth`` segments: the camera's first vertex is
    on the wall, no two cell vertices are consecutive and the last vertex's light goes to a
    spot, so the vertices 2 .. max_depth - 1 hold at most (max_depth - 1) // 2 cells."""
    return (int(max_depth) - 1) // 2


def pair_index(a: np.ndarray, b: np.ndarray, n_cells: int) -> np.ndarray:
    """The index of the unordered pair {a, b} (the diagonal included) among the
    n_cells (n_cells + 1) / 2 pairs: row-major over the upper triangle, int64."""
    lo, hi = np.minimum(a, b).astype(np.int64), np.maximum(a, b).astype(np.int64)
    return lo * n_cells - lo * (lo - 1) // 2 + (hi - lo)


class PathTally:
    """The tally of one render: S, D and the targets' light from three or more visits, for
    the target values ``F`` (T, J) and a film of ``n_pixels`` (P) pixels, ``n_spots`` (L)
    spots, paths of up to ``visits`` (K) cell visits. Units of the integrator's AOVs."""

    def __init__(self, F: np.ndarray, n_pixels: int, n_spots: int, visits: int):
        self.F = np.asarray(F, np.float64)
        self.rows = np.ascontiguousarray(self.F.T)  # (J, T): a visit's weights, gathered by row
        T, J = self.F.shape
        self.P, self.L, self.K, self.J = int(n_pixels), int(n_spots), int(visits), J
        # (parts x pixels, spots): a sample's light goes to one row, every spot at once
        self.S = np.zeros((J * self.P, self.L))
        self.D = np.zeros((J * (J + 1) // 2 * self.P, self.L)) if self.K >= 2 else None
        self.high = np.zeros((T, self.L * self.P))  # three or more visits, per target

    def add(self, pixel: np.ndarray, values: np.ndarray) -> None:
        """One pass of samples: ``pixel`` (n,), ``values`` (K + K L, n) the integrator's AOVs
        (the cells met in order, then the light after k = 1..K visits per spot)."""
        K, L, P = self.K, self.L, self.P
        ids = values[:K].astype(np.int64)
        for k in range(1, K + 1):
            light = values[K + (k - 1) * L : K + k * L]
            keep = np.flatnonzero(np.any(light != 0.0, axis=0))
            if not keep.size:
                continue
            light, pix, met = light[:, keep], pixel[keep], ids[:k, keep]
            if k == 1:
                self._bin(self.S, met[0] * P + pix, light)
            elif k == 2:
                self._bin(self.D, pair_index(met[0], met[1], self.J) * P + pix, light)
            else:
                self._weigh(light, pix, met)

    def _weigh(self, light: np.ndarray, pix: np.ndarray, met: np.ndarray) -> None:
        """Samples of k >= 3 visits (``met`` (k, n) their cells): each weighed for every target
        by f_{j_1} ... f_{j_k}, grouped by the first cell j_1 so that only the targets that
        light it are weighed (a fifth of them for a units target)."""
        L, P = self.L, self.P
        order = np.argsort(met[0], kind="stable")
        bounds = np.flatnonzero(np.r_[True, np.diff(met[0][order]) != 0, True])
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            group = order[a:b]
            lit = np.flatnonzero(self.F[:, met[0, group[0]]])  # the targets lighting j_1
            if not lit.size:
                continue
            rows = self.rows[:, lit]  # (J, T lit)
            weight = np.broadcast_to(rows[met[0, group[0]]], (len(group), len(lit)))
            for j in met[1:, group]:
                weight = weight * np.take(rows, j, axis=0)  # (n, T lit)
            index = (np.arange(L)[:, None] * P + pix[group][None, :]).ravel()
            cols = np.broadcast_to(np.arange(len(group)), (L, len(group))).ravel()
            values = light[:, group].ravel()
            spread = sparse.csr_matrix((values, (index, cols)), shape=(L * P, len(group)))
            self.high[lit] += (spread @ weight).T

    @staticmethod
    def _bin(out: np.ndarray, index: np.ndarray, light: np.ndarray) -> None:
        """out[i] += the sum of light[:, s] (L,) over the samples s of index i, in sample order
        (a stable sort, then each run of one index summed: a bincount's sums, without its
        pass over every row of ``out``)."""
        order = np.argsort(index, kind="stable")
        index = index[order]
        starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
        by_sample = np.ascontiguousarray(light.T)  # (n, L)
        out[index[starts]] += np.add.reduceat(by_sample[order], starts, axis=0)

    def compose(self, n_samples: int) -> np.ndarray:
        """(T, L, P) float64: every target's mean light over ``n_samples`` samples a pixel."""
        T, J, L, P = len(self.F), self.J, self.L, self.P
        y = self.high.reshape(T, L, P).copy()

        def add(weight, light):  # (T, Q) weights of Q tallied parts (Q P, L): one GEMM
            y[:] += (weight @ light.reshape(weight.shape[1], P * L)).reshape(T, P, L).swapaxes(1, 2)

        add(self.F, self.S)
        if self.D is not None:
            a, b = np.triu_indices(J)  # row-major: the order of pair_index
            add(self.F[:, a] * self.F[:, b], self.D)
        return y / n_samples


@dataclass(frozen=True)
class SharedSet:
    """A set's stacks from one shared render: ``Y`` (T, L, H, W) float32 (W m^-2 sr^-1), the
    Monte Carlo variance of each pixel ``mc_var`` (T, L, H, W) and of each stack's total
    ``total_var`` (T,), both of the mean, from the batches' spread (batches - 1 dof)."""

    Y: np.ndarray
    mc_var: np.ndarray
    total_var: np.ndarray


def render_targets(pt: MitsubaTransport, F, seed: int | None = None, batches: int = 4):
    """The :class:`SharedSet` of the targets ``F`` (T, J) in ``pt``'s scene (the cell_paths
    estimator, its depth, its three_bounce): each stack the mean of ``batches`` independent
    tallies (:func:`tally_batches`), plus the closed form's three-bounce light under
    three_bounce="closed"."""
    if int(batches) < 2:
        raise ValueError(f"batches={batches}: the Monte Carlo variance needs at least 2")
    runs = tally_batches(pt, F, seed, batches)
    Y = runs.mean(axis=0)
    closed = closed_light(pt, F)
    if closed is not None:
        Y += closed
    B = len(runs)
    mc_var = runs.var(axis=0, ddof=1) / B
    total_var = runs.sum(axis=(2, 3, 4)).var(axis=0, ddof=1) / B
    return SharedSet(Y.astype(np.float32), mc_var.astype(np.float32), total_var)


def closed_light(pt: MitsubaTransport, F) -> np.ndarray | None:
    """(T, L, H, W) float64: the closed form's three-bounce light of each target of ``F``
    (T, J) that ``pt`` adds under three_bounce="closed" (the tally leaves it out); else None."""
    if pt.three_bounce != "closed":
        return None
    return np.stack([pt.closed_form().render(f).numpy() for f in np.reshape(F, (len(F), -1))])


def tally_batches(
    pt: MitsubaTransport, F, seed: int | None = None, batches: int = 4, start: int = 0
):
    """(B, T, L, H, W) float64: ``batches`` independent estimates of what ``pt`` (cell_paths)
    traces for each target of ``F`` (T, J) (without the closed three-bounce part under
    three_bounce="closed"), each from one tally of ``pt.spp`` samples a pixel in each of
    cell_paths's two passes with every cell lit: batches ``start`` .. ``start + batches - 1``
    (:func:`batch_seed`; ``seed`` defaults to pt's): same seed, same bytes, and more batches
    extend a render."""
    F = np.asarray(F, np.float64).reshape(len(F), -1)
    sc = pt.scene
    L, (H, W), J = sc.n_spots, sc.shape, sc.n_cells
    if F.shape[1] != J or F.min() < 0.0 or F.max() > 1.0:
        raise ValueError(f"F must be (targets, {J}) cell values in [0, 1], got {F.shape}")
    mi_scene, seed, K = tally_scene(pt, seed)
    runs = np.empty((int(batches), len(F), L, H, W))
    bar = Progress(int(batches), f"shared render ({len(F)} targets, {pt.spp} spp)", unit="batch")
    for b in range(int(batches)):
        tally = PathTally(F, H * W, L, K)
        for _, pixel, values in tally_passes(mi_scene, pt.spp, batch_seed(seed, start + b)):
            tally.add(pixel, values)
        runs[b] = tally.compose(pt.spp).reshape(len(F), L, H, W)
        bar.update(1)
    bar.close()
    return runs


def batch_seed(seed: int, b: int) -> int:
    """Batch ``b``'s seed in a shared render of seed ``seed``: (seed * 1000003 + b) mod 2^32
    (its second pass that + 2^31)."""
    return (int(seed) * 1000003 + int(b)) % 2**32


def tally_scene(
    pt: MitsubaTransport,
    seed: int | None = None,
    fractions=SHARED_FRACTIONS,
    cell_choice: str = SHARED_CHOICE,
):
    """(the loaded Mitsuba scene with every cell lit, its integrator recording each path's
    tally at the cells' part's probabilities ``fractions`` and ``cell_choice``; the seed, pt's
    if None; K, the most cell visits of a path): what a shared render of ``pt``'s scene and
    settings traces."""
    if pt.estimator != "cell_paths":
        raise ValueError(f"a shared render needs the cell_paths estimator, not {pt.estimator}")
    K = max_visits(pt.max_depth)
    tally_pt = MitsubaTransport(
        pt.scene,
        pt.spot,
        estimator="cell_paths",
        spp=pt.spp,
        sampler=pt.sampler,
        max_depth=pt.max_depth,
        three_bounce=pt.three_bounce,
        threads=pt.threads,
    )
    tally_pt.visits = K  # its integrator records each path's tally, not a stack
    tally_pt.sampling = {"fractions": tuple(fractions), "cell_choice": cell_choice}
    seed = tally_pt._prepare(pt.seed if seed is None else seed)
    return tally_pt.loaded_scene(np.ones(pt.scene.n_cells)), seed, K


def tally_passes(mi_scene, spp: int, seed: int):
    """Yields (pass: FIRST_CELLS or FIRST_REST, pixel (n,), values (K + K L, n)) for the samples
    of one batch of seed ``seed`` (:func:`batch_seed`) in ``mi_scene`` (:func:`tally_scene`):
    ``spp`` a pixel in each of cell_paths's two passes."""
    import drjit as dr

    from nlos_render.mitsuba.variant import mitsuba

    integrator = mi_scene.integrator()
    for first, s in ((FIRST_CELLS, seed), (FIRST_REST, (seed + 2**31) % 2**32)):
        integrator.first = dr.opaque(mitsuba().UInt32, first)
        for pixel, values in sample_passes(mi_scene, spp, s, True, MAX_PASS_BYTES):
            yield first, pixel, values
