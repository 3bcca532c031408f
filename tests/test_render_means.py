"""render_means: Mitsuba's samples, each pixel's averaged in a fixed order (the same bytes for the
same seed on any thread count), against mi.render's film."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_cfg

from nlos_render.mitsuba.render import render_means
from nlos_render.mitsuba.transport import MitsubaTransport
from nlos_render.mitsuba.variant import mitsuba

SCENE = {"scene.target.distance": 0.1}
F = np.zeros(16)
F[[0, 5, 6, 9, 15]] = 1.0


def loaded(estimator: str, resolution=(8, 8), **kw):
    """(the transport, its loaded cell scene showing F)."""
    cfg = small_cfg(**SCENE, **{"scene.camera.resolution": list(resolution)})
    mt = MitsubaTransport.from_config(cfg, estimator=estimator, spp=4, **kw)
    mt.render(F, seed=1)
    return mt, mt.loaded_scene(F)


@pytest.mark.parametrize(
    "estimator, kw, aovs",
    [
        ("cell_paths", {"max_depth": 5, "sampler": "independent"}, True),
        ("targeted", {}, True),
        ("path", {"max_depth": 5, "sampler": "independent"}, False),
    ],
)
def test_render_means_averages_the_samples_mi_render_draws(estimator, kw, aovs):
    """The same samples as mi.render's film: per pixel within float32 rounding of the sum
    (1e-6 of the brightest pixel); Monte Carlo noise at 48 spp is ~1e-1."""
    mi = mitsuba()
    _, scene = loaded(estimator, **kw)
    film = np.array(mi.render(scene, spp=48, seed=mi.UInt32(7)))
    ref = film[..., 1:] if aovs else film[..., :1]
    ours = render_means(scene, 48, 7, aovs=aovs)
    assert ours.shape == ref.shape and ours.dtype == np.float32
    assert np.abs(ref).max() > 0
    assert np.abs(ours - ref).max() <= 1e-6 * np.abs(ref).max()
    other = render_means(scene, 48, 8, aovs=aovs)
    assert np.abs(other - ref).max() > 1e-3 * np.abs(ref).max()  # another seed: other samples


def test_an_spp_that_is_not_a_power_of_two_gives_the_same_bytes_on_any_thread_count():
    """16 x 16 px at 96 spp: 24576 samples, more than one of Dr.Jit's work blocks, a pixel's
    samples split across blocks (mi.render's atomic adds then follow the threads' timing)."""
    import drjit as dr

    _, scene = loaded("targeted", resolution=(16, 16))
    before = dr.thread_count()
    try:
        stacks = []
        for threads in (2, 1, 2, 3):
            dr.set_thread_count(threads)
            stacks.append(render_means(scene, 96, 11).tobytes())
    finally:
        dr.set_thread_count(before)
    assert len(set(stacks)) == 1


def test_a_film_larger_than_the_llvm_wavefront_is_refused():
    import drjit as dr

    if not dr.is_jit_v(mitsuba().Float):
        pytest.skip("the scalar variant renders with mi.render")
    _, scene = loaded("targeted")
    with pytest.raises(ValueError, match="wavefront"):
        render_means(scene, 2**26, 0)


def test_past_the_memory_budget_the_samples_come_in_passes_of_one_seeded_sampler():
    """A budget of 12 samples a pixel (8 x 8 px, 9 spot AOVs, 4 bytes each) draws 48 spp in 4
    passes: the same bytes on every call, other samples than one pass draws (the sampler runs
    on), the same light (totals within 30%: the pass's Monte Carlo sd is 2.5%, a pass weighted
    wrongly would be 4x off)."""
    import drjit as dr

    from nlos_render.mitsuba.cell_paths import FIRST_CELLS

    _, scene = loaded("cell_paths", max_depth=5, sampler="independent")
    scene.integrator().first = dr.opaque(mitsuba().UInt32, FIRST_CELLS)
    budget = 8 * 8 * 12 * 4 * 9
    passes = [render_means(scene, 48, 7, max_bytes=budget) for _ in range(2)]
    single = render_means(scene, 48, 7)
    assert passes[0].tobytes() == passes[1].tobytes()
    assert not np.array_equal(passes[0], single)
    assert passes[0].sum() == pytest.approx(single.sum(), rel=0.3)
    first = render_means(scene, 12, 7)  # the first pass alone is a 12-spp render
    assert not np.array_equal(first, passes[0])
