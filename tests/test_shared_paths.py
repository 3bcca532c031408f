"""shared_paths: one render with every cell lit, reweighted per target, against cell_paths's
own render of each target (independent renders, statistically)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg

from nlos_render.mitsuba.shared_paths import (
    PathTally,
    max_visits,
    pair_index,
    render_targets,
    tally_batches,
)
from nlos_render.mitsuba.transport import MitsubaTransport
from nlos_render.transport.crosscheck import paired_agreement

# the board 0.1 m from the wall: pairs of cells carry ~30% of the light, depth 7 three visits
SCENE = {"scene.target.distance": 0.1, "scene.camera.resolution": [8, 8]}
DEPTH, SPP, B = 7, 64, 8


def targets() -> np.ndarray:
    """Three binary targets and a grey one (values in (0, 1): the weights f_j f_k with j = k
    and the product over three visits are not the binary ones)."""
    rng = np.random.default_rng(0)
    F = (rng.random((4, 16)) < 0.5).astype(float)
    F[3] = rng.uniform(0.2, 1.0, 16)
    return F


def transport(depth=DEPTH, **kw):
    cfg = small_cfg(**SCENE)
    return MitsubaTransport.from_config(
        cfg, estimator="cell_paths", max_depth=depth, spp=SPP, sampler="independent", **kw
    )


@pytest.fixture(scope="module")
def renders():
    """(shared batches (B, T, L, H, W), per-target renders (T, B, L, H, W)) at depth 7."""
    pt = transport()
    F = targets()
    shared = tally_batches(pt, F, seed=3, batches=B)
    per = np.stack([np.stack([pt.render(f, seed=100 + k) for k in range(B)]) for f in F])
    return F, shared, per


def total_z(a: np.ndarray, b: np.ndarray) -> float:
    """The difference of two sets of independent renders' totals, in standard errors."""
    ta, tb = a.reshape(len(a), -1).sum(1), b.reshape(len(b), -1).sum(1)
    return (ta.mean() - tb.mean()) / np.sqrt(ta.var(ddof=1) / len(ta) + tb.var(ddof=1) / len(tb))


def test_the_shared_render_estimates_what_each_target_renders(renders):
    """Per target (binary and grey), per pixel and pooled: the shared tally's batches and
    cell_paths's renders of that target are two estimators of one stack."""
    F, shared, per = renders
    for t in range(len(F)):
        result = paired_agreement(shared[:, t], per[t])
        assert result.passed, (t, str(result))
        assert abs(total_z(shared[:, t], per[t])) < 4.0


def test_the_test_sees_a_dropped_order_and_binary_weights(renders):
    """Its power: the same tally at depth 5 (two visits: the records of three and the sixth
    and seventh bounces left out, ~1.5% of the light) lies > 3 standard errors below the
    depth-7 renders (the four targets' light together; measured over 5 seeds 4.6-7.5), and the
    grey target's light weighted as if it were binary (f rounded) is not its light (9-12)."""
    F, _, per = renders
    five = tally_batches(transport(depth=5), F, seed=3, batches=B)
    assert max_visits(5) == 2 and max_visits(DEPTH) == 3
    assert -total_z(five.sum(1), per.sum(0)) > 3.0
    rounded = tally_batches(transport(), np.round(F[3:]), seed=3, batches=B)[:, 0]
    assert abs(total_z(rounded, per[3])) > 4.0


def test_same_seed_same_bytes_and_the_closed_part():
    pt = transport(depth=5, three_bounce="closed")
    F = targets()[:2]
    a = render_targets(pt, F, seed=5, batches=2)
    b = render_targets(pt, F, seed=5, batches=2)
    assert a.Y.tobytes() == b.Y.tobytes() and a.mc_var.tobytes() == b.mc_var.tobytes()
    c = render_targets(pt, F, seed=6, batches=2)
    assert c.Y.tobytes() != a.Y.tobytes()
    # the closed three-bounce light is added, not traced: the tally alone holds none of it
    runs = tally_batches(pt, F, seed=5, batches=2)
    closed = np.stack([pt.closed_form().render(f).numpy() for f in F])
    assert np.allclose(a.Y, runs.mean(0) + closed, rtol=1e-5, atol=0)
    assert a.total_var.shape == (2,) and np.all(a.total_var > 0)


def test_pair_index_orders_the_pairs_as_triu_indices():
    J = 7
    a, b = np.triu_indices(J)
    assert np.array_equal(pair_index(a, b, J), np.arange(len(a)))
    assert np.array_equal(pair_index(b, a, J), np.arange(len(a)))  # unordered


def test_tally_bins_each_level():
    """One sample of each kind, by hand: a cell alone, a pair, three visits."""
    F = np.array([[1.0, 0.5, 0.0], [0.25, 1.0, 1.0]])
    tally = PathTally(F, n_pixels=2, n_spots=1, visits=3)
    ids = np.array([[2, 0, 1], [-1, 1, 2], [-1, -1, 0]], float)  # per visit, per sample
    light = np.array([[3.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 7.0]])  # per level
    tally.add(np.array([1, 0, 1]), np.concatenate([ids, light]))
    y = tally.compose(1).reshape(2, 2)  # (T, P)
    expect = np.zeros((2, 2))
    expect[:, 1] += 3.0 * F[:, 2]  # cell 2 alone, pixel 1
    expect[:, 0] += 5.0 * F[:, 0] * F[:, 1]  # cells 0 then 1, pixel 0
    expect[:, 1] += 7.0 * F[:, 1] * F[:, 2] * F[:, 0]  # cells 1, 2, 0, pixel 1
    assert np.allclose(y, expect)


def test_bad_input_is_refused():
    pt = transport(depth=5)
    with pytest.raises(ValueError, match="targets, 16"):
        render_targets(pt, np.ones((2, 15)))
    with pytest.raises(ValueError, match="batches=1"):
        render_targets(pt, np.ones((2, 16)), batches=1)
    cfg = small_cfg(**SCENE)
    with pytest.raises(ValueError, match="cell_paths"):
        render_targets(MitsubaTransport.from_config(cfg), np.ones((1, 16)))
