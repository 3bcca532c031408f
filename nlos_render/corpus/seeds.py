"""Seeds and splits of a corpus: each sample's own seed, the train/val/test codes."""

from __future__ import annotations

import logging

import numpy as np

from nlos_render.pipeline import rng_for

log = logging.getLogger(__name__)

STREAM_SAMPLE, STREAM_SPLIT = 2, 3  # beside pipeline's STREAM_TARGET = 0, STREAM_NOISE = 1
STREAM_BACKGROUND = 4  # default_rng([seed, 4]): the corpus's one background capture
STREAM_CALIBRATION = 5  # default_rng([sample_seed, 5]): a sample's calibration offsets
SPLITS = ("train", "val", "test")


# --------------------------------------------------------------------------------------------
# seeds and split
def sample_seed(seed: int, index: int) -> int:
    """Sample ``index``'s own seed: SeedSequence([seed, 2, index]).generate_state(1, uint64).

    The sample's target draws from ``default_rng([sample_seed, 0])`` and its noise from
    ``default_rng([sample_seed, 1])`` (:func:`nlos_render.pipeline.rng_for`)."""
    ss = np.random.SeedSequence([int(seed), STREAM_SAMPLE, int(index)])
    return int(ss.generate_state(1, np.uint64)[0])


def split_codes(n: int, test: int, train_val, seed: int, classes: int = 0) -> np.ndarray:
    """(n,) uint8, 0 train / 1 val / 2 test, from a permutation by ``default_rng([seed, 3])``:
    its first ``test`` samples are test (with ``classes`` > 0, sample i being of class
    i mod classes: the first test/classes of each class, so every glyph is tested alike), and
    the rest split ``train_val`` (ratio, rounded) in permutation order."""
    order = rng_for(seed, STREAM_SPLIT).permutation(n)
    if classes:
        cls = order % classes
        rank = np.empty(n, dtype=np.int64)  # rank of each sample within its class's order
        for c in range(classes):
            rank[cls == c] = np.arange(np.count_nonzero(cls == c))
        order = order[np.lexsort((np.arange(n), rank))]  # round-robin over the classes
    rest = n - test
    n_val = int(round(rest * train_val[1] / (train_val[0] + train_val[1])))
    codes = np.zeros(n, dtype=np.uint8)
    codes[order[:test]] = 2
    codes[order[test : test + n_val]] = 1
    return codes
