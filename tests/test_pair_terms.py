"""The pair-term decoder (nlos_learn/decoders/interreflection.py): stacks with every wall <->
board order decoded by statistical re-linearisation, where a linear decoder cannot."""

from __future__ import annotations

import numpy as np


def test_pair_term_decoder_decodes_the_light_a_linear_decoder_cannot(tmp_path):
    """The board 0.1 m from the wall, stacks with every order (SNR 32 dB, 3-8 units of 4x4):
    of 8 targets the lattice decoder of each cell's basis alone gets none exact, the pair-term
    decoder (statistical re-linearisation, nlos_learn/decoders/interreflection.py) at least 7
    (measured: 11 of the first 12 under the vector sampler, 4 of 4 under the exact one)."""
    from omegaconf import OmegaConf
    from test_background_capture import SMALL

    from nlos_learn.decoders.interreflection import PairTermDecoder
    from nlos_learn.decoders.refine import LatticeDecoder, LikelihoodSearch
    from nlos_render.corpus.config import compose
    from nlos_render.corpus.sampler import Sampler

    cache = str(tmp_path / "basis")
    cfg = compose(
        [*SMALL, f"corpus.basis_cache={cache}", "scene.target.distance=0.1", "noise.snr_db=32"]
        + ["noise.background_capture=per_sample"]  # every stack at 32 dB
        + ["target.min_units=3", "target.max_units=8", "transport.orders=-1"]
    )
    sampler = Sampler(cfg)
    like = LikelihoodSearch(OmegaConf.to_container(cfg, resolve=True), "all", cache)
    pair, alone = PairTermDecoder(like, sampler.factors), LatticeDecoder(like)
    hits = {"pair": 0, "alone": 0}
    for i in range(8):
        s = sampler.sample(i)
        y, truth = s.y.reshape(-1).astype(np.float64) / like.peak, s.f.reshape(-1) > 0.5
        hits["pair"] += np.array_equal(pair(y) > 0.5, truth)
        hits["alone"] += np.array_equal(alone(y) > 0.5, truth)
    assert hits["pair"] >= 7 and hits["alone"] == 0
