"""The UNet's shape rules: scales, channels, no InstanceNorm on 1x1 maps, heads, targets."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from nlos_learn.config import compose
from nlos_learn.models.unet import UNet, build_model, output_sizes, target_images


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
