"""Which stored path-traced set a study reads, and the quadrature its models are built at: the
options the path-traced studies share (``bench_path_traced.py`` makes the sets)."""

from __future__ import annotations

import numpy as np
from bench_path_traced import (
    QUADRATURES,
    auto_depth,
    model_arguments,
    render_shared_set,
    set_config,
    shared_path,
    stacks_path,
)

from nlos_learn.bayes.bound import test_indices
from nlos_render.mitsuba.cell_paths import REVISION
from nlos_render.mitsuba.shared_paths import TALLY_REVISION


def add_set_arguments(ap) -> None:
    """``--set-depth``, ``--shared``, ``--tail`` and ``--quadrature`` on the parser ``ap``."""
    ap.add_argument("--set-depth", type=int, default=0, help="the set rendered to this depth")
    ap.add_argument(
        "--shared",
        action="store_true",
        help="the set from one shared render (bench_path_traced.py --shared: every stored batch)",
    )
    model_arguments(ap)


def set_options(args, assume=()) -> dict:
    """:func:`stored_set`'s keywords from the parsed options of :func:`add_set_arguments`: the
    models with the quadrature's overrides and then ``assume``."""
    extra = [*QUADRATURES[args.quadrature], *assume]
    return {
        "depth": args.set_depth,
        "extra": extra,
        "shared": args.shared,
        "tail": args.tail == "model",
    }


def set_of(label: str, targets: int, args):
    """:func:`stored_set` as the parsed options ``args`` choose it."""
    return stored_set(label, targets, **set_options(args))


def stored_set(label: str, targets: int, depth: int = 0, extra=(), shared=False, tail=False):
    """(the set's corpus config (the overrides ``extra`` last: a decoder's assumption), the
    indices of its first ``targets`` test targets, their path-traced clean stacks (T, L, H, W),
    the key [targets, spp, depth, ..., closed, REVISION(, TALLY_REVISION)], the set's Monte
    Carlo residual (T, L, H, W) or None) of the set made at ``depth`` (0: auto's). Per target
    (``render_set``: no residual kept with it) or, ``shared``, from one shared render
    (``render_shared_set`` with every stored batch: spp in the key their sum, the residual
    their contrast; ``tail``: the model's orders past the set's depth added)."""
    depth = depth or auto_depth(label)
    path = shared_path(label, depth) if shared else stacks_path(label, depth)
    if not path.exists():
        flag = " --shared B" if shared else ""
        raise SystemExit(
            f"no {path}: run bench_path_traced.py --scenes '{label}' --depth {depth}{flag} first"
        )
    z = np.load(path)  # an npz: its arrays read when asked for
    key = z["key"]
    if not shared:
        cfg = set_config(label, extra)
        return cfg, test_indices(cfg, int(key[0]))[:targets], z["Y"][:targets], key, None
    n, spp, _, batches, closed, revision, *tally = (int(k) for k in key)
    tally = tally[0] if tally else 1  # stored before shared_paths kept its TALLY_REVISION
    if (revision, tally) != (REVISION, TALLY_REVISION):  # render_shared_set would render anew
        raise SystemExit(
            f"{path} is of cell_paths revision {revision}, shared tally {tally}: this code's "
            f"are {REVISION}, {TALLY_REVISION} (render it again: bench_path_traced.py --shared)"
        )
    three = "closed" if closed else "traced"
    truth, idx, Y, _, residual = render_shared_set(
        label, n, spp, batches, depth, three, tail=tail, extra=extra
    )
    key = np.array([n, spp * batches, *key[2:]])
    residual = None if residual is None else residual[:targets]
    return truth.cfg, idx[:targets], Y[:targets], key, residual
