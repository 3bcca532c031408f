"""The UNet's shape rules: scales, channels, no InstanceNorm on 1x1 maps, heads, targets; NLOS-OT's
shapes, stage losses and freezing."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from nlos_learn.config import compose
from nlos_learn.losses import MultiScaleLoss
from nlos_learn.models.nlos_ot import NLOSOT
from nlos_learn.models.registry import build_model
from nlos_learn.models.unet import UNet, output_sizes, target_images
from nlos_learn.train import batch_loss, torch_settings


def test_scales_channels_and_norms():
    m = UNet(75, (32, 32), depth=5, base=8, cap=32)
    convs = [layer[0] for layer in m.down]
    assert [c.out_channels for c in convs] == [8, 16, 32, 32, 32]  # doubling up to the cap
    norms = [any(isinstance(x, nn.InstanceNorm2d) for x in layer) for layer in m.down]
    assert norms == [False, True, True, True, False]  # none on layer 1 and on the 1x1 map
    m.train()
    outs = m(torch.randn(1, 75, 32, 32))  # batch 1 in training mode: a 1x1 InstanceNorm would raise
    assert [tuple(o.shape) for o in outs] == [(1, 1, 8, 8), (1, 1, 16, 16), (1, 1, 32, 32)]
    assert output_sizes((32, 32)) == [(8, 8), (16, 16), (32, 32)]
    assert all(0 < o.min() and o.max() < 1 for o in outs)  # sigmoid heads


def test_non_square_and_shallow():
    m = UNet(27, (16, 32), depth=3, base=4, cap=16, head="identity")
    outs = m(torch.randn(2, 27, 16, 32))
    assert [tuple(o.shape[-2:]) for o in outs] == [(4, 8), (8, 16), (16, 32)]
    assert any(isinstance(x, nn.InstanceNorm2d) for x in m.down[-1])  # 2x4: normalised


def test_shape_errors():
    with pytest.raises(ValueError, match="multiple of 2\\^depth = 32"):
        UNet(75, (48, 48), depth=5)
    with pytest.raises(ValueError, match="depth=2"):
        UNet(75, (32, 32), depth=2)
    m = UNet(75, (32, 32), depth=5, base=4, cap=8)
    with pytest.raises(ValueError, match="does not match the model's \\(75, 32, 32\\)"):
        m(torch.randn(1, 27, 32, 32))


def test_dropout_and_tanh_heads_unet_ss():
    cfg = compose(["model=unet_ss", "model.resolution=[32,32]", "model.depth=5", "model.base=4"])
    m = build_model(cfg.model, 75, (32, 32))
    assert sum(isinstance(x, nn.Dropout) for x in m.modules()) == 3
    x = torch.randn(1, 75, 32, 32)
    m.train()
    assert not torch.equal(m(x)[-1], m(x)[-1])  # dropout is active
    m.eval()
    a, b = m(x)[-1], m(x)[-1]
    assert torch.equal(a, b) and 0 <= a.min() and a.max() <= 1


def test_paper_model_shapes():
    cfg = compose(["model=unet_paper"])
    m = build_model(cfg.model, 75, (256, 256)).eval()
    assert len(m.down) == 8 and m.down[-1][0].out_channels == 512
    with torch.no_grad():
        outs = m(torch.zeros(1, 75, 256, 256))
    assert [o.shape[-1] for o in outs] == [64, 128, 256]


def test_target_images_nearest_then_area():
    f = torch.arange(16, dtype=torch.float32).view(1, 1, 4, 4)
    coarse, mid, full = target_images(f, [(2, 2), (8, 8), (16, 16)])
    assert torch.equal(full[0, 0, 4:8, 8:12], torch.full((4, 4), f[0, 0, 1, 2].item()))
    assert torch.equal(mid, f.repeat_interleave(2, -2).repeat_interleave(2, -1))
    assert torch.allclose(coarse[0, 0], torch.tensor([[2.5, 4.5], [10.5, 12.5]]))
    with pytest.raises(ValueError, match="not a multiple"):
        target_images(f, [(6, 6)])


def test_nlos_ot_shapes():
    cfg = compose(["model=nlos_ot_cpu", "model.depth=4", "model.base=4", "model.latent=6"])
    m = build_model(cfg.model, 75, (16, 32))
    assert isinstance(m, NLOSOT)
    m.train()
    x, f_img = torch.randn(1, 75, 16, 32), torch.rand(1, 1, 16, 32)
    sizes = [(4, 8), (8, 16), (16, 32)]
    for outs in (m(x), m.autoencode(f_img)):
        assert [tuple(o.shape[-2:]) for o in outs] == sizes
        assert all(0 < o.min() and o.max() < 1 for o in outs)  # sigmoid heads
    assert m.target_encoder(f_img).shape == m.stack_encoder(x).shape == (1, 6, 1, 2)
    with pytest.raises(ValueError, match="does not match the model's \\(1, 16, 32\\)"):
        m.autoencode(torch.rand(1, 2, 16, 32))
    with pytest.raises(ValueError, match="multiple of 2\\^depth = 16"):
        NLOSOT(75, (24, 24), depth=4)


def test_nlos_ot_stage_losses_train_the_right_parameters():
    """Stage 1 (autoencoder) learns: its loss falls; stage 2 with the autoencoder frozen
    gives gradients to the stack encoder only."""
    torch.manual_seed(0)
    m = NLOSOT(75, (16, 16), depth=4, base=8, cap=16, latent=8)
    f = (torch.rand(8, 1, 4, 4) > 0.5).float()  # blocky targets, 4x4 cells
    x = torch.randn(8, 75, 16, 16)
    loss_fn, sizes = MultiScaleLoss([0.6, 0.8, 1.0], [0.6, 0.8, 1.0], 0.05), output_sizes((16, 16))
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    losses = []
    with torch_settings(threads=1):
        for _ in range(60):
            loss = batch_loss(m, loss_fn, x, f, sizes, 1)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            losses.append(loss.item())
    assert losses[-1] < 0.3 * losses[0]
    assert all(p.grad is None for p in m.stack_encoder.parameters())  # stage 1 leaves it alone
    m.freeze_autoencoder(True)
    opt.zero_grad(set_to_none=True)
    batch_loss(m, loss_fn, x, f, sizes, 2, latent_weight=1.0).backward()
    assert all(p.grad is None for p in m.autoencoder_parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in m.stack_encoder.parameters())
