"""Which network a ``model`` config names: the one module that knows every model (each model
module imports only the building blocks below it, never this registry)."""

from __future__ import annotations

from torch import nn

from nlos_learn.models.front import StackFront
from nlos_learn.models.nlos_ot import NLOSOT
from nlos_learn.models.subspace import SubspaceMLP
from nlos_learn.models.unet import NLOS_OT, SUBSPACE, UNet


def build_model(cfg, in_channels: int, size: tuple[int, int], cells=None, basis=None) -> nn.Module:
    """The network a ``model`` config node names (:class:`nlos_learn.config.ModelConfig`):
    ``name: nlos_ot`` builds :class:`nlos_learn.models.nlos_ot.NLOSOT`, ``subspace_mlp``
    :class:`nlos_learn.models.subspace.SubspaceMLP` (needs the target's ``cells``; ``basis``
    A (M, J), or None for buffers that a state dict fills), any other name a UNet."""
    if cfg.name == SUBSPACE:
        return SubspaceMLP(
            in_channels,
            size,
            tuple(cells),
            basis=basis,
            hidden=int(cfg.hidden),
            layers=int(cfg.layers),
            prior_var=float(cfg.prior_var),
            head=str(cfg.head),
        )
    front = None
    kind = str(cfg.get("front", "none"))
    if kind != "none":
        front = StackFront(in_channels, size, tuple(cells), basis, lmmse=kind == "lmmse")
    if cfg.name == NLOS_OT:
        return NLOSOT(
            in_channels,
            size,
            depth=int(cfg.depth),
            base=int(cfg.base),
            cap=int(cfg.cap),
            latent=int(cfg.latent),
            front=front,
        )
    return UNet(
        in_channels,
        size,
        depth=int(cfg.depth),
        base=int(cfg.base),
        cap=int(cfg.cap),
        head=str(cfg.head),
        dropout=float(cfg.dropout),
        dropout_layers=int(cfg.dropout_layers),
        front=front,
    )


def fit_fronts(model: nn.Module, x, f) -> int:
    """Fit every :class:`StackFront` in ``model`` to training items x (N, C, H, W), f (N, 1,
    rows, cols); returns how many there were."""
    fronts = [m for m in model.modules() if isinstance(m, StackFront)]
    for front in fronts:
        front.fit(x, f)
    return len(fronts)
