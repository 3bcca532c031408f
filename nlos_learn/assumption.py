"""What a decoder may know: the scene a user assumes, never the truth the test data were made with.

``nlos-eval`` builds every physics-based method (lattice, posterior, solvers, refine, the physics
front) from the *assumed* corpus config: the run's own data config, changed only by the explicit
``assume.<key>=<value>`` overrides. A test corpus (``corpus_dir=``) supplies stacks and truths and
nothing else; every physics key where it differs from the assumption is reported
(:func:`mismatch`). Stacks reach the methods in the assumption's units: radiance divided by the
assumed scene's reference peak (:class:`InAssumedUnits`), so a dimmer laser is seen as dimmer.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from nlos_render.config import ConfigError, plain
from nlos_render.errors import leaves

# the groups of a corpus config that make the physics a decoder models (the rest is
# bookkeeping: sample count, shards, dtype, seeds, caches)
PHYSICS = ("scene", "target", "noise", "transport")
PREFIX = "assume."


def assume_overrides(overrides) -> list[str]:
    """Command-line overrides with ``assume.<key>=v`` turned into Hydra's ``++assume.<key>=v``
    (the node starts empty, so its keys are added, not overridden)."""
    return [f"++{o}" if o.startswith(PREFIX) else o for o in overrides]


def run_corpus_config(train_cfg: DictConfig) -> dict:
    """The resolved corpus config of an nlos-train run's own data (its materialised corpus's
    manifest, or the config its stream composes): what its user assumes by default."""
    from nlos_learn.datasets import generate_config
    from nlos_render.corpus.manifest import read_manifest

    d = train_cfg.data
    if d.source == "corpus":
        return read_manifest(d.corpus_dir)["config"]
    return OmegaConf.to_container(generate_config(d), resolve=True)


def assumed_config(run_config: dict, assume) -> dict:
    """``run_config`` with the ``assume`` overrides ({dotted or nested key: value}) applied and
    validated as ``nlos-generate`` validates; a key that is not a physics key of the run's
    config is a ConfigError naming ``assume.<key>``."""
    from nlos_render.corpus.config import validate_generate

    given = leaves(plain(assume) or {})
    known = leaves(run_config)
    cfg = OmegaConf.create(copy.deepcopy(run_config))
    for key, value in given.items():
        if key not in known or key.split(".")[0] not in PHYSICS:
            raise ConfigError(
                f"{PREFIX}{key}", value, f"is no key of the run's {'/'.join(PHYSICS)} config"
            )
        OmegaConf.update(cfg, key, value, merge=False)
    try:
        validate_generate(cfg)
    except ConfigError as err:
        raise ConfigError(f"{PREFIX}{err.key}", err.value, err.reason) from None
    return OmegaConf.to_container(cfg, resolve=True)


def mismatch(assumed: dict, actual: dict) -> dict[str, list]:
    """{key: [assumed, actual]} for every physics leaf where the data differ from the
    assumption (a key only one side has counts, with None on the other side); {} when they
    agree."""
    a = {k: v for k, v in leaves(assumed).items() if k.split(".")[0] in PHYSICS}
    b = {k: v for k, v in leaves(actual).items() if k.split(".")[0] in PHYSICS}
    out = {}
    for key in sorted(a.keys() | b.keys()):
        va, vb = a.get(key), b.get(key)
        if va != vb:
            out[key] = [va, vb]
    return out


def reference_peak(corpus_config: dict, basis_cache=None) -> float:
    """The all-cells-on stack's peak radiance (W m^-2 sr^-1) of a corpus config."""
    from nlos_render.corpus.sampler import Sampler

    return float(Sampler(OmegaConf.create(corpus_config), basis_cache).reference_peak())


class InAssumedUnits(torch.utils.data.Dataset):
    """(x, f) of ``base`` with x's images (channels 0, 3, 6, ...) multiplied by ``factor`` =
    the data's reference peak / the assumed one: radiance over the assumed scene's peak, the
    units every method was built in. x (3 L, H, W); the spot-coordinate planes unchanged."""

    def __init__(self, base, factor: float):
        self.base, self.factor = base, float(factor)
        self.names = getattr(base, "names", None)  # hand-made targets keep their names

    def __len__(self) -> int:
        return len(self.base)

    def __getitem__(self, k: int):
        x, f = self.base[k]
        if self.factor != 1.0:
            x = x.clone()
            x[0::3] *= np.float32(self.factor)
        return x, f
