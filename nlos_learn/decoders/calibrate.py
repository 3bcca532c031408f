"""Self-calibration: the scene a decoder assumes, corrected continuously from the stacks.

A real setup is never the config: the board sits millimetres off, tilted, the laser a few
percent weaker. The lattice decoder is exact under its model and wrong under a 0.5% gain or a
2 mm distance error, so :class:`SelfCalibratingDecoder` estimates the scene from the data:

1. **Geometry, without f or gain** (variable projection): around the assumed scene the basis is
   linearised, A(theta) = A + sum_k theta_k D_k (central differences of exact bases, one per
   key and sign; theta = offsets of ``scene.target.distance``, ``center``, ``yaw``,
   ``pitch`` ...), and theta minimises the weighted residual of the stacks outside
   range(A(theta)), |P_perp(theta) W^1/2 y|^2 / s^2 + |theta / sigma|^2 (sigma: the spread
   the user's calibration leaves; s^2 the residual's scale). That residual does not depend
   on f or on the gain. Gauss-Newton with Kaufman's Jacobian -P_perp (W^1/2 D_k) f_ls.
   Jointly over a set of stacks of one setup (:meth:`SelfCalibratingDecoder.calibrate`: the
   bases are then rebuilt exactly at the estimate and the fit repeated, which removes the
   linearisation's bias), then per stack from there.
2. **f and the gain**: the lattice decoder under A(theta) with the gain integrated out
   (:class:`~nlos_learn.decoders.refine.LatticeDecoder`, ``gain_sigma``).
3. **Refinement with f known**: Gauss-Newton on (theta, gain) of |W^1/2 (y - g A(theta) f)|^2
   plus the prior, where f now pins what the projection leaves loose (the lateral offset),
   then f decoded again under the refined scene; until f stops changing.

Units: stacks y (M,) as every method gets them, radiance over the assumed scene's reference
peak; bases in the same units.
"""

from __future__ import annotations

import copy

import numpy as np
from omegaconf import OmegaConf

from nlos_learn.decoders.refine import LatticeDecoder

# default spread of what a user's calibration leaves (1 sigma), and the central-difference
# step of each key; a key "a.b.0" is element 0 of the list a.b
SPREAD = {
    "scene.target.distance": 0.01,  # m
    "scene.target.center.0": 0.01,  # m
    "scene.target.center.1": 0.01,  # m
    "scene.target.yaw": 1.0,  # deg
    "scene.target.pitch": 1.0,  # deg
}
# the lateral offset: only a fit to known targets (fit_known) pins it
LATERAL = ("scene.target.center.0", "scene.target.center.1")
STEP = {
    "scene.target.distance": 2e-3,
    "scene.target.center.0": 2e-3,
    "scene.target.center.1": 2e-3,
    "scene.target.yaw": 0.5,
    "scene.target.pitch": 0.5,
}


def _split(key: str) -> tuple[str, int | None]:
    head, _, tail = key.rpartition(".")
    return (head, int(tail)) if tail.isdigit() else (key, None)


def _node(config: dict, path: str):
    """The value at a dotted ``path`` of a plain (resolved) config."""
    node = config
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(f"{path}: no such key in the corpus config")
        node = node[part]
    return node


def value_of(config: dict, key: str) -> float:
    """The number at ``key`` of a plain corpus config ("a.b.0": element 0 of the list a.b)."""
    path, i = _split(key)
    v = _node(config, path)
    return float(v if i is None else v[i])


def with_values(config: dict, values: dict[str, float]) -> dict:
    """A copy of the plain config ``config`` with each key set to its value."""
    cfg = copy.deepcopy(config)
    for key, v in values.items():
        path, i = _split(key)
        head, _, leaf = path.rpartition(".")
        parent = _node(cfg, head) if head else cfg
        if i is None:
            parent[leaf] = float(v)
        else:
            parent[leaf] = [*parent[leaf][:i], float(v), *parent[leaf][i + 1 :]]
    return cfg


def basis_matrix(config: dict, spots, basis_cache, peak: float) -> np.ndarray:
    """A (M, J) float64 of a corpus config, radiance over ``peak`` (W m^-2 sr^-1)."""
    from nlos_learn.datasets import sampler_matrix
    from nlos_render.corpus.sampler import Sampler

    sampler = Sampler(OmegaConf.create(config), basis_cache)
    return sampler_matrix(sampler, spots) * (sampler.reference_peak() / peak)


def linear_terms(A, D, f) -> tuple[np.ndarray, np.ndarray]:
    """(A f (M,), (D_k f)_k (M, K)) of A (M, J), D (K, M, J), f (J,)."""
    return A @ f, np.einsum("kmj,j->mk", D, f)


class LinearScene:
    """A(theta) ~ A + sum_k theta_k D_k about ``config``: A (M, J), D (K, M, J), theta the
    offsets (config units) of ``keys`` from the config's values; radiance over ``peak``."""

    def __init__(self, config: dict, keys, spots="all", basis_cache=None, peak: float = 1.0):
        self.config, self.keys = config, list(keys)
        self.spots, self.basis_cache, self.peak = spots, basis_cache, float(peak)
        self.centre = np.array([value_of(config, k) for k in self.keys])
        self.A = basis_matrix(config, spots, basis_cache, peak)
        D = []
        for k, v in zip(self.keys, self.centre, strict=True):
            h = STEP.get(k, 1e-3 * max(abs(v), 1.0))
            up, down = (
                basis_matrix(with_values(config, {k: v + s}), spots, basis_cache, peak)
                for s in (h, -h)
            )
            D.append((up - down) / (2 * h))
        self.D = np.stack(D) if D else np.zeros((0, *self.A.shape))

    def matrix(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=np.float64)
        return self.A if not theta.any() else self.A + np.tensordot(theta, self.D, 1)

    def terms(self, f) -> tuple[np.ndarray, np.ndarray]:
        """(A f (M,), dA(theta) f / dtheta (M, K)): the stack of f and its derivatives."""
        return linear_terms(self.A, self.D, f)

    def moved(self, theta) -> LinearScene:
        """The scene re-linearised (exact bases) at ``theta``."""
        values = dict(zip(self.keys, self.centre + np.asarray(theta), strict=True))
        return LinearScene(
            with_values(self.config, values), self.keys, self.spots, self.basis_cache, self.peak
        )


def fit_geometry(
    lin: LinearScene,
    Y: np.ndarray,
    w: np.ndarray,
    sigma,
    mean=None,
    f_mean: float = 0.0,
    f_var: float = 1.0,
    iterations: int = 30,
    precision=None,
) -> np.ndarray:
    """theta (K,) minimising sum_s |P_perp(theta) W^1/2 y_s|^2 / s^2 + |(theta - mean) / sigma|^2
    over the stacks Y (M, S), W = diag(w^2) (w (M,)); s^2 the residual's mean square per degree
    of freedom at the start, ``mean`` (default 0) where the assumed scene lies in ``lin``'s
    offsets. Gauss-Newton from ``mean`` with Kaufman's Jacobian -P_perp (W^1/2 D_k) f_s, f_s
    each stack's ridge estimate under the prior f ~ (f_mean, f_var I) (the unconstrained least
    squares would carry cond(A)^2 times the noise into it); a step that does not lower the
    objective is halved. ``precision`` (K, K), when given, replaces diag(sigma^-2) in the prior
    (e.g. what a fit to known targets left); sigma still bounds the steps."""
    sigma = np.asarray(sigma, dtype=np.float64)
    mean = np.zeros(len(sigma)) if mean is None else np.asarray(mean, dtype=np.float64)
    theta = mean.copy()
    Yw = Y * w[:, None]
    M, S = Y.shape
    J = lin.A.shape[1]
    prior = np.diag(1.0 / sigma**2) if precision is None else np.asarray(precision)

    def at(th):
        Q, R = np.linalg.qr(lin.matrix(th) * w[:, None])
        res = Yw - Q @ (Q.T @ Yw)
        return Q, R, res, float(np.sum(res * res))

    Q, R, res, rr = at(theta)
    s2 = rr / (S * (M - J))
    cost = rr / s2 + float((theta - mean) @ prior @ (theta - mean))
    for _ in range(iterations):
        ridge = s2 / f_var
        F = np.linalg.solve(R.T @ R + ridge * np.eye(J), R.T @ (Q.T @ Yw) + ridge * f_mean)
        cols = []
        for Dk in lin.D:
            B = (Dk * w[:, None]) @ F
            cols.append(-(B - Q @ (Q.T @ B)).reshape(-1))
        Jm = np.stack(cols, axis=1)  # (M S, K)
        H = Jm.T @ Jm / s2 + prior
        step = np.linalg.solve(H, -(Jm.T @ res.reshape(-1)) / s2 - prior @ (theta - mean))
        for _ in range(6):  # within 3 sigma of the assumption: the linear model's range
            trial = mean + np.clip(theta + step - mean, -3 * sigma, 3 * sigma)
            Qt, Rt, rest, rrt = at(trial)
            c = rrt / s2 + float((trial - mean) @ prior @ (trial - mean))
            if c <= cost:
                break
            step = 0.5 * step
        else:
            break  # no step lowers it: a minimum (or the linear model's edge)
        theta, Q, R, res, cost = trial, Qt, Rt, rest, c
        if np.all(np.abs(step) < 1e-4 * sigma):
            break
    return theta


def fit_known(
    lin: LinearScene,
    Y: np.ndarray,
    F: np.ndarray,
    W2: np.ndarray,
    theta,
    gains,
    sigma,
    gain_sigma: float,
    mean=None,
    iterations: int = 10,
    precision=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(theta (K,), gains (S,), the precision (K, K) of theta with the gains eliminated)
    minimising sum_s |W_s^1/2 (y_s - g_s A(theta) f_s)|^2 + |(theta - mean) / sigma|^2 +
    sum_s ((g_s - 1) / gain_sigma)^2 over stacks Y (M, S) of known targets F (S, J), W_s =
    diag(W2[:, s]) (the noise's inverse variance). Gauss-Newton, the gains eliminated by their
    Schur complement (one scalar per stack), each step kept within 3 sigma of ``mean``.
    ``lin.terms(f)`` gives A(theta) f = a + D theta (a (M,), D (M, K)): any model linear in
    theta for a fixed f (LinearScene; the radiosity model, calibrate_pairs.RadiosityScene).
    ``precision`` (K, K), when given, replaces diag(sigma^-2) in the prior.

    With f known the residual is smooth in every key, the lateral offset too: the projection
    of :func:`fit_geometry` leaves that one flat (a shifted board is another f), and the
    lattice decoder under a 1 mm lateral error already decodes other states."""
    sigma = np.asarray(sigma, dtype=np.float64)
    K, S = len(sigma), Y.shape[1]
    mean = np.zeros(K) if mean is None else np.asarray(mean, dtype=np.float64)
    theta = np.asarray(theta, dtype=np.float64).copy()
    gains = np.asarray(gains, dtype=np.float64).copy()
    AF, DF = zip(*(lin.terms(F[s]) for s in range(S)), strict=True)
    pg = 1.0 / gain_sigma**2
    prior = np.diag(1.0 / sigma**2) if precision is None else np.asarray(precision)
    H = prior
    for _ in range(iterations):
        H = prior.copy()
        b = -prior @ (theta - mean)
        cross = []
        for s in range(S):
            w2, g = W2[:, s], gains[s]
            Af = AF[s] + DF[s] @ theta
            r = Y[:, s] - g * Af
            Jt = g * DF[s]
            htg, hgg = Jt.T @ (w2 * Af), float(Af @ (w2 * Af)) + pg
            bg = float(Af @ (w2 * r)) - pg * (g - 1.0)
            H += Jt.T @ (w2[:, None] * Jt) - np.outer(htg, htg) / hgg
            b += Jt.T @ (w2 * r) - htg * bg / hgg
            cross.append((htg, hgg, bg))
        step = np.linalg.solve(H, b)
        theta = mean + np.clip(theta + step - mean, -3 * sigma, 3 * sigma)
        dg = np.array([(bg - htg @ step) / hgg for htg, hgg, bg in cross])
        gains = 1.0 + np.clip(gains + dg - 1.0, -3 * gain_sigma, 3 * gain_sigma)
        if np.all(np.abs(step) < 1e-5 * sigma) and np.all(np.abs(dg) < 1e-7):
            break
    return theta, gains, H


def refine_with_f(
    lin: LinearScene, y, f, w2, theta, gain, sigma, gain_sigma, mean=None, iterations: int = 10
) -> tuple[np.ndarray, float]:
    """(theta, gain) of :func:`fit_known` for one stack y (M,) and its decoded f (J,)."""
    theta, gains, _ = fit_known(
        lin, y[:, None], f[None], w2[:, None], theta, [gain], sigma, gain_sigma, mean, iterations
    )
    return theta, float(gains[0])


class KeyPrior:
    """The calibrated keys' Gaussian prior, in the offsets (K,) of the scene a decoder is
    linearised at (key units: m, deg ...). Before any known capture: centred on the assumed
    scene with precision diag(sigma^-2) (``precision`` None); after a fit to known targets
    (:meth:`after_known`): centred on that fit with its precision (K, K). ``shift(theta)``
    follows a re-linearisation at ``theta``: the assumption and the centre move by -theta."""

    def __init__(self, sigma):
        self.sigma = np.asarray(sigma, dtype=np.float64)
        self.assumption = np.zeros(len(self.sigma))  # the assumed scene's offsets
        self.centre = self.assumption
        self.precision = None

    @property
    def known(self) -> bool:
        """Whether known captures have set the prior."""
        return self.precision is not None

    def shift(self, theta) -> None:
        self.assumption = self.assumption - theta
        self.centre = self.centre - theta

    def after_known(self, precision) -> None:
        """The known fit's scene (the current one, offset 0) and its precision (K, K)."""
        self.centre = np.zeros(len(self.sigma))
        self.precision = np.asarray(precision, dtype=np.float64)

    def __call__(self) -> tuple[np.ndarray, np.ndarray | None]:
        """(centre (K,), precision (K, K) or None for diag(sigma^-2))."""
        return self.centre, self.precision


class SelfCalibratingDecoder:
    """y (M,) -> f (J,): the lattice decoder under a scene estimated from the data (module
    docstring), the gain integrated out. ``keys`` {key: sigma} says which keys are
    calibrated and how far the assumption may be off; ``calibrate(Y)`` first fits them jointly
    over a set of stacks of one setup (else each stack starts from the assumption). ``last``
    holds the last search, ``history`` per stack the fitted values, gain and rounds."""

    def __init__(
        self,
        likelihood,
        corpus_config: dict,
        keys: dict[str, float] | None = None,
        gain_sigma: float = 0.05,
        spots="all",
        basis_cache=None,
        rounds: int = 3,
        per_stack: bool = False,
        relinearise: int = 5,
        fallback_nodes: int = 2_000_000,
        **lattice,
    ):
        self.keys = dict(SPREAD if keys is None else keys)  # {key: sigma}
        self.sigma = np.array(list(self.keys.values()), dtype=np.float64)
        self.gain_sigma, self.rounds = float(gain_sigma), int(rounds)
        self.relinearise = int(relinearise)  # at most this many exact re-linearisations
        self.per_stack = bool(per_stack)  # after calibrate(): still refit each stack's geometry
        self.likelihood = likelihood
        peak = float(likelihood.peak)
        self.lin = LinearScene(corpus_config, self.keys, spots, basis_cache, peak)
        self.key_prior = KeyPrior(self.sigma)
        self.w = 1.0 / np.sqrt(likelihood.p)
        p = likelihood.prior  # f's prior mean and variance per cell, for the ridge estimates
        lit = 0.5 * (p.n_min + p.n_max) / p.cells
        self.f_prior = (p.value * lit, p.value**2 * lit * (1.0 - lit))
        self.lattice = dict(lattice)
        self.assumed_A = self.lin.A  # exact at the assumption
        self._cached: list = []  # (A, its likelihood) of the last two scenes decoded under
        self.fallback_nodes = int(fallback_nodes)
        base = LatticeDecoder(likelihood, **lattice)
        self.prior, self.log_prior = base.prior, base.log_prior
        self.history: list[dict] = []
        self.last = None
        self.joint: dict | None = None
        self.known_gains: list[float] = []  # calibrate(known=...): each known capture's gain

    def calibrate(self, Y: np.ndarray | None, known=None) -> dict:
        """Fit the calibrated keys jointly over a set of stacks of one setup; later stacks
        start from there. Returns {key: value}.

        ``known`` = (Yk (M, S'), Fk (S', J)): captures of known targets (Fk the cells' values,
        as the decoder returns them) fitted first, gains and all keys with f known
        (:func:`fit_known`), the only fit that pins the lateral offset; what it leaves, its
        precision, is then the prior of the fit to the stacks Y (M, S) of unknown targets
        (:func:`fit_geometry`, by projection). Each fit re-linearises the bases exactly at its
        estimate and fits again until the step is below 2% of the spread."""
        if known is not None and len(self.sigma):
            Yk = np.asarray(known[0], dtype=np.float64)
            Fk = np.asarray(known[1], dtype=np.float64) / self.prior.value
            W2 = np.stack([1.0 / self.likelihood.noise_variance(y) for y in Yk.T], axis=1)
            gains = np.ones(Yk.shape[1])
            for _ in range(self.relinearise):
                theta, gains, precision = fit_known(
                    self.lin,
                    Yk,
                    Fk,
                    W2,
                    np.zeros(len(self.sigma)),
                    gains,
                    self.sigma,
                    self.gain_sigma,
                    self.key_prior.assumption,
                )
                self._move(theta)
                if np.all(np.abs(theta) < 0.02 * self.sigma):
                    break
            self.key_prior.after_known(precision)  # from here on what the known targets left
            self.known_gains = gains.tolist()
        if Y is not None and np.size(Y) and len(self.sigma):
            Y = np.asarray(Y, dtype=np.float64)
            for _ in range(self.relinearise):
                centre, precision = self.key_prior()
                theta = fit_geometry(
                    self.lin, Y, self.w, self.sigma, centre, *self.f_prior, precision=precision
                )
                self._move(theta)
                if np.all(np.abs(theta) < 0.02 * self.sigma):  # the linearisation's bias is gone
                    break
        self.joint = dict(zip(self.lin.keys, self.lin.centre.tolist(), strict=True))
        return self.joint

    def _move(self, theta) -> None:
        """Re-linearise at ``theta``: the assumption and the prior's centre follow."""
        self.lin = self.lin.moved(theta)
        self.key_prior.shift(theta)

    def _decode(self, y: np.ndarray, A: np.ndarray, gain: float, sigma=None, **budget):
        """(f (J,) 0/1, its gain, the likelihood, the search) of y under A, the gain integrated
        out around ``gain`` (the stack divided by it, so the prior on the rest stays at 1) with
        relative spread ``sigma`` (default ``gain_sigma``; 0: the gain taken as known)."""
        # one setup: the same calibrated and assumed A for every stack, their likelihoods kept
        hit = [like for B, like in self._cached if B is A]
        like = hit[0] if hit else self.likelihood.with_matrix(A)
        if not hit:
            self._cached = [*self._cached[-1:], (A, like)]
        sigma = self.gain_sigma if sigma is None else sigma
        dec = LatticeDecoder(like, gain_sigma=sigma, **(self.lattice | budget))
        f = dec(y / gain) / dec.prior.value
        return f, gain * dec.last_gain, like, dec.last

    def _energy(self, y, A, f, gain, w2) -> float:
        """-log p(y, f) (nats, up to a constant) of a decode under a common weighting w2."""
        r = y - gain * (A @ f)
        return 0.5 * float(w2 @ (r * r)) - float(self.log_prior[int(round(f.sum()))])

    def __call__(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        theta = np.zeros(len(self.sigma))
        if len(self.sigma) and (self.joint is None or self.per_stack):  # this stack's geometry
            centre, precision = self.key_prior()
            theta = fit_geometry(
                self.lin, y[:, None], self.w, self.sigma, centre, *self.f_prior, precision=precision
            )
        A = self.lin.matrix(theta)
        f, gain, like, last = self._decode(y, A, 1.0)
        rounds = 1
        while rounds < self.rounds and len(self.sigma) and (self.joint is None or self.per_stack):
            rounds += 1
            w2 = 1.0 / like.noise_variance(y / gain) / gain**2
            theta, gain = refine_with_f(
                self.lin,
                y,
                f,
                w2,
                theta,
                gain,
                self.sigma,
                self.gain_sigma,
                self.key_prior.centre,
            )
            A = self.lin.matrix(theta)
            g, gain, like, last = self._decode(y, A, gain)
            if np.array_equal(g, f):
                break
            f = g
        values = self.lin.centre + theta
        record = dict(zip(self.lin.keys, values.tolist(), strict=True)) | {"gain": gain}
        if len(self.sigma):
            # the assumed scene as it is, its gain too (the decoder as it was, on a search
            # budget): where it explains the stack better, keep it. The fit can chase noise
            # where the stacks say little about the geometry.
            w2 = 1.0 / self.likelihood.noise_variance(y)
            f0, g0, _, last0 = self._decode(
                y, self.assumed_A, 1.0, sigma=0.0, max_nodes=self.fallback_nodes
            )
            if self._energy(y, self.assumed_A, f0, g0, w2) < self._energy(y, A, f, gain, w2):
                f, last = f0, last0
                values = self.lin.centre + self.key_prior.assumption
                record = dict(zip(self.lin.keys, values.tolist(), strict=True)) | {"gain": g0}
                record["assumed"] = True
        self.last = last
        self.history.append(record | {"rounds": rounds})
        return self.prior.value * f
