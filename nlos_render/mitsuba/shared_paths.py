"""Every target of a test set from one path-traced render: ``cell_paths``'s paths, traced once
with every cell lit, reweighted per target (``render_targets``).

Each cell's BSDF is linear in its value f_j (rho_t f_j, and the Phong lobe's k_s f_j), and an
unlit cell is black, not absent: the scene's geometry, and so every path, is the same for every
f. A path that meets the cells j_1, ..., j_k (in order, repeats included) and then a spot
carries f_{j_1} ... f_{j_k} times its light with every cell lit. So the light of the paths
traced once with f = 1, each weighted by that product for target f, is an unbiased estimate of
what ``cell_paths`` renders for f, for every f at once. The tally keeps it in three parts,
accumulated over the samples of every pixel:

- one visit: S (L, J, P), the light per cell j: y += sum_j f_j S_j;
- two visits: D (L, J (J + 1) / 2, P), per unordered pair j <= k: y += sum f_j f_k D_jk;
- three or more: each sample's record, reweighted for every target as it is drawn.

The cells are chosen uniformly (every cell lit) instead of by the target's lit area, so a
target lit over a fraction q of the board gets ~1/q as much variance from the paths chosen on
the cells; the render costs that once for every target of the set. Its Monte Carlo errors are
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
        T, J = self.F.shape
        self.P, self.L, self.K, self.J = int(n_pixels), int(n_spots), int(visits), J
        self.S = np.zeros((self.L, J * self.P))
        self.D = np.zeros((self.L, J * (J + 1) // 2 * self.P)) if self.K >= 2 else None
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
            else:  # each sample weighed for every target: f_{j_1} ... f_{j_k}
                weight = np.prod(self.F[:, met], axis=1).T  # (n, T)
                rows = (np.arange(L)[:, None] * P + pix[None, :]).ravel()
                cols = np.broadcast_to(np.arange(len(keep)), (L, len(keep))).ravel()
                spread = sparse.csr_matrix((light.ravel(), (rows, cols)), shape=(L * P, len(keep)))
                self.high += (spread @ weight).T

    @staticmethod
    def _bin(out: np.ndarray, index: np.ndarray, light: np.ndarray) -> None:
        for l, row in enumerate(light):
            out[l] += np.bincount(index, weights=row, minlength=out.shape[1])

    def compose(self, n_samples: int) -> np.ndarray:
        """(T, L, P) float64: every target's mean light over ``n_samples`` samples a pixel."""
        T, J, L, P = len(self.F), self.J, self.L, self.P
        y = self.high.reshape(T, L, P).copy()

        def add(weight, light):  # (T, Q) weights of Q tallied parts (L, Q P): BLAS, by spot
            for l in range(L):
                y[:, l] += weight @ light[l].reshape(weight.shape[1], P)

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
    cell_paths's two passes with every cell lit: batches ``start`` .. ``start + batches - 1``.
    Batch b uses the seed (seed * 1000003 + b) mod 2^32 (``seed`` defaults to pt's), its
    second pass that + 2^31: same seed, same bytes, and more batches extend a render."""
    import drjit as dr

    from nlos_render.mitsuba.variant import mitsuba

    if pt.estimator != "cell_paths":
        raise ValueError(f"a shared render needs the cell_paths estimator, not {pt.estimator}")
    F = np.asarray(F, np.float64).reshape(len(F), -1)
    sc = pt.scene
    L, (H, W), J = sc.n_spots, sc.shape, sc.n_cells
    if F.shape[1] != J or F.min() < 0.0 or F.max() > 1.0:
        raise ValueError(f"F must be (targets, {J}) cell values in [0, 1], got {F.shape}")
    K = max_visits(pt.max_depth)
    tally_pt = MitsubaTransport(
        sc,
        pt.spot,
        estimator="cell_paths",
        spp=pt.spp,
        sampler=pt.sampler,
        max_depth=pt.max_depth,
        three_bounce=pt.three_bounce,
        threads=pt.threads,
    )
    tally_pt.visits = K  # its integrator records each path's tally, not a stack
    seed = tally_pt._prepare(pt.seed if seed is None else seed)
    mi_scene = tally_pt.loaded_scene(np.ones(J))
    integrator = mi_scene.integrator()
    mi = mitsuba()
    runs = np.empty((int(batches), len(F), L, H, W))
    bar = Progress(int(batches), f"shared render ({len(F)} targets, {pt.spp} spp)", unit="batch")
    for b in range(int(batches)):
        s = (seed * 1000003 + start + b) % 2**32
        tally = PathTally(F, H * W, L, K)
        for first, s_pass in ((FIRST_CELLS, s), (FIRST_REST, (s + 2**31) % 2**32)):
            integrator.first = dr.opaque(mi.UInt32, first)
            for pixel, values in sample_passes(mi_scene, pt.spp, s_pass, True, MAX_PASS_BYTES):
                tally.add(pixel, values)
        runs[b] = tally.compose(pt.spp).reshape(len(F), L, H, W)
        bar.update(1)
    bar.close()
    return runs
