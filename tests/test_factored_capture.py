"""nlos_render/camera/factored_capture.py: the one-pass stored stack is, byte for byte, the three
steps one after another (the factored clean stack, the fast or vector capture, the float16
encode) for
every background subtraction, tiles that do not divide the image (40 x 40 px: 1024 + 576),
binned and unbinned pixels and the exact branch; Sampler.stored is encode(sample(i).y) and
the stream's items; bad output arrays and overflow are one-line errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from test_background_capture import SMALL

from nlos_learn.data import BasisStream
from nlos_render.camera.factored_capture import stored_half_stack
from nlos_render.corpus.config import compose
from nlos_render.corpus.manifest import CorpusError
from nlos_render.corpus.sampler import Sampler, encode, storage_scale
from nlos_render.transport.basis_factors import TILE

ONE_PASS = [
    "scene.camera.resolution=[40,40]",
    "noise.sampler=fast",
    "noise.background_capture=once",
    "noise.calibration_stacks=8",
    "corpus.factor_tol=1e-5",
    "corpus.dtype=float16",
]


@pytest.fixture(scope="module", params=["fast", "vector"])
def sampler(tmp_path_factory, request):
    tmp = tmp_path_factory.mktemp("one_pass")
    cache = f"corpus.basis_cache={tmp / 'basis'}"
    cfg = compose([*SMALL, *ONE_PASS, cache, f"noise.sampler={request.param}"])
    s = Sampler(cfg)
    assert s.one_pass and s.stack_shape[1] * s.stack_shape[2] % TILE != 0
    return s


def scale_of(sampler) -> float:
    return storage_scale("float16", sampler.reference_peak())


@pytest.mark.parametrize(
    "subtraction, given",
    [("captured", True), ("captured", False), ("ideal", False), ("none", False)],
)
@pytest.mark.parametrize(
    "pixels, gain, exact_below", [(1, 1.0, 1.0), (4, 1.0, 3.0), (1, 1e-3, 200.0)]
)
def test_one_pass_is_the_three_steps(sampler, subtraction, given, pixels, gain, exact_below):
    model, captured = sampler.once
    model = dataclasses.replace(
        model,
        k=model.k * gain,
        pixels=pixels,
        exact_below=exact_below,
        background_subtraction=subtraction,
    )
    b, scale = sampler.background, scale_of(sampler)
    flat = sampler.target_of(3)[1].reshape(-1)
    y = sampler.factors.stack(flat).reshape(sampler.stack_shape)
    if gain < 1:  # the exact branch drawn for many values
        lam = pixels * (model.k * (y + b) + model.dark_current)
        assert np.mean(lam < exact_below) > 0.2
    background = captured if given else None
    rng = lambda: np.random.default_rng(11)  # noqa: E731
    want = encode(
        model.apply(y, b, rng(), background=background, dtype=np.float32), "float16", scale
    )
    out = np.empty(sampler.stack_shape, np.float16)
    stored_half_stack(model, sampler.factors, flat, b, background, rng(), scale, out)
    assert np.array_equal(out.view(np.uint16), want.view(np.uint16))


def test_sampler_stored_is_the_sample_and_the_stream(sampler):
    scale = scale_of(sampler)
    stream = BasisStream(sampler.cfg)
    for i in (0, 5):
        out = np.empty(sampler.stack_shape, np.float16)
        f, params = sampler.stored(i, scale, out)
        whole = sampler.sample(i)
        assert np.array_equal(
            out.view(np.uint16), encode(whole.y, "float16", scale).view(np.uint16)
        )
        assert np.array_equal(f, whole.f) and params == whole.params
        x, fs = stream[i]
        assert torch.equal(x, stream._item(whole.y, whole.f)[0]) and torch.equal(
            fs[0], torch.from_numpy(f)
        )


def test_bad_output_and_overflow(sampler):
    model, captured = sampler.once
    flat = sampler.target_of(0)[1].reshape(-1)
    rng = np.random.default_rng(0)
    for bad in (
        np.empty(sampler.stack_shape, np.float32),
        np.empty((*sampler.stack_shape[:2], 2 * sampler.stack_shape[2]), np.float16)[..., ::2],
    ):
        with pytest.raises(ValueError, match="C-contiguous float16"):
            stored_half_stack(
                model, sampler.factors, flat, sampler.background, captured, rng, 1.0, bad
            )
    out = np.empty(sampler.stack_shape, np.float16)
    with pytest.raises(CorpusError) as err:
        sampler.stored(0, 1e30, out)
    assert "overflows float16" in str(err.value) and "\n" not in str(err.value)
