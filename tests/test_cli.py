"""nlos-render end to end: outputs, an independent recomputation from meta.json, determinism,
and bad input (exit 2, one line, nothing written)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nlos_render.config.schema import THREE_BOUNCE
from nlos_render.io import read_stack_exr

SMALL = ["scene.camera.resolution=[24,20]", "scene.target.cells=[5,5]", "scene.scan.grid=[3,3]"]


def run(tmp: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "nlos_render.cli.render", f"hydra.run.dir={tmp}", *args]
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def recompute_from_meta(meta: dict, m: int = 24) -> np.ndarray:
    """The radiometric stack from meta.json alone (point spot): m x m midpoint rule per cell."""
    px = meta["pixels"]
    h, w = px["shape"]
    origin, du, dv = (np.array(px[k]) for k in ("origin", "du", "dv"))
    r, c = np.mgrid[0:h, 0:w]
    wall = origin + (c[..., None] + 0.5) * du + (r[..., None] + 0.5) * dv  # (H, W, 3)
    tg = meta["target"]
    ax = np.array(tg["cell_axes"])
    n_t = np.array(tg["normal"])
    t = (np.arange(m) + 0.5) / m - 0.5
    offsets = (t[:, None, None] * ax[0] + t[None, :, None] * ax[1]).reshape(-1, 3)
    area = np.linalg.norm(np.cross(ax[0], ax[1])) / len(offsets)
    rho_w, rho_t = meta["wall"]["albedo"], tg["albedo"]
    power = meta["laser"]["power"] * meta["laser"]["profile"]["transmission"]
    out = np.zeros((len(meta["laser"]["spots"]), h, w))
    for l, s in enumerate(np.array(meta["laser"]["spots"])):
        for centre, f in zip(np.array(tg["cells"]), tg["values"], strict=True):
            if f == 0:
                continue
            x = centre + offsets  # (M, 3)
            d1 = x - s
            r1 = np.linalg.norm(d1, axis=1)
            e_x = rho_w / np.pi * power * (d1[:, 2] / r1) * (-(d1 @ n_t) / r1) / r1**2
            d2 = wall[:, :, None, :] - x  # (H, W, M, 3)
            r2 = np.linalg.norm(d2, axis=-1)
            g = (d2 @ n_t / r2) * (-d2[..., 2] / r2) / r2**2
            out[l] += rho_w / np.pi * (rho_t * f / np.pi) * (g * e_x).sum(-1) * area
    return out


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    proc = run(
        out,
        *SMALL,
        THREE_BOUNCE,  # the meta-only recomputation below has no interreflection
        "scene.laser.profile=point",
        "transport.cell_order=6",
        "transport.report_conditioning=true",
        "seed=5",
    )
    return out, proc


def test_outputs_and_meta(rendered):
    out, proc = rendered
    for name in (
        "stack.exr",
        "stack_noisy.exr",
        "stack.png",
        "stack_noisy.png",
        "target.png",
        "meta.json",
    ):
        assert (out / name).stat().st_size > 0, name
    assert str(out) in proc.stdout and "average SNR 15.76 dB" in proc.stdout
    meta = json.loads((out / "meta.json").read_text())
    for key in (
        "units",
        "pixels",
        "wall",
        "laser",
        "target",
        "transport",
        "config",
        "versions",
        "seed",
        "git",
        "noise",
        "conditioning",
    ):
        assert key in meta
    assert meta["units"] == {"length": "m", "power": "W", "value": "W m^-2 sr^-1", "angle": "rad"}
    assert meta["pixels"]["shape"] == [24, 20]
    assert len(meta["laser"]["spots"]) == 9 and meta["seed"] == 5
    assert meta["config"]["scene"]["camera"]["resolution"] == [24, 20]
    names, stack = read_stack_exr(out / "stack.exr")
    assert names == [f"l{i:02d}" for i in range(9)] and stack.shape == (9, 24, 20)
    assert stack.dtype == np.float32
    _, noisy = read_stack_exr(out / "stack_noisy.exr")
    snr = 10 * np.log10(
        (stack.astype(float) ** 2).sum((1, 2)) / ((noisy - stack.astype(float)) ** 2).sum((1, 2))
    )
    assert snr.mean() == pytest.approx(15.76, abs=1.0)  # one realisation of 9 x 480 pixels


def test_stack_recomputed_independently_from_meta(rendered):
    out, _ = rendered
    meta = json.loads((out / "meta.json").read_text())
    _, stack = read_stack_exr(out / "stack.exr")
    ref = recompute_from_meta(meta)
    assert np.abs(stack - ref).max() / np.abs(ref).max() < 1e-4


def test_the_default_adds_every_wall_board_order(rendered, tmp_path):
    """Without transport.orders the closed form keeps every wall <-> board order: light the
    three-bounce stack lacks, on every pixel, about 2% at the default 0.5 m."""
    out, _ = rendered
    run(tmp_path, *SMALL, "scene.laser.profile=point", "transport.cell_order=6", "seed=5")
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["transport"]["orders"] == -1 and meta["config"]["transport"]["orders"] == -1
    _, every = read_stack_exr(tmp_path / "stack.exr")
    _, three = read_stack_exr(out / "stack.exr")
    assert (every.astype(float) >= three * (1 - 1e-6)).all()
    assert 1.005 < every.sum() / three.sum() < 1.1


def test_same_config_and_seed_same_bytes(rendered, tmp_path):
    out, _ = rendered
    run(
        tmp_path,
        *SMALL,
        THREE_BOUNCE,  # the meta-only recomputation below has no interreflection
        "scene.laser.profile=point",
        "transport.cell_order=6",
        "transport.report_conditioning=true",
        "seed=5",
    )
    for name in ("stack.exr", "stack_noisy.exr", "meta.json"):
        assert (out / name).read_bytes() == (tmp_path / name).read_bytes(), name


@pytest.mark.parametrize(
    "override, key",
    [
        ("scene.target.distance=-0.2", "scene.target.distance"),
        ("scene.laser.power=nan", "scene.laser.power"),
        ("target=glyph target.glyph=Q", "target.glyph"),
        ("scene.scan.center=[-9,0]", "scene.scan.center"),
    ],
)
def test_bad_value_one_line_exit_2_nothing_written(tmp_path, override, key):
    dest = tmp_path / "run"
    proc = run(dest, *SMALL, *override.split(), check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0], proc.stderr
    assert not dest.exists()


def test_glyph_sweep_multirun(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "nlos_render.cli.render",
        "-m",
        f"hydra.sweep.dir={tmp_path}",
        *SMALL,
        "target=glyph",
        "target.glyph=K,Z",
        "scene.target.cells=[8,8]",
        "noise=none",
        "pictures=false",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    metas = [json.loads((tmp_path / str(i) / "meta.json").read_text()) for i in (0, 1)]
    assert [m["config"]["target"]["glyph"] for m in metas] == ["K", "Z"]
    assert metas[0]["target"]["values"] != metas[1]["target"]["values"]


def test_mitsuba_transport_end_to_end(tmp_path):
    proc = run(
        tmp_path,
        *SMALL,
        "transport=mitsuba",
        "render.spp=16",
        "noise=none",
        "pictures=false",
        "scene.laser.profile=point",
    )
    assert "transport mitsuba/targeted, 16 spp" in proc.stdout
    assert "three bounces only" in proc.stdout  # and how to render every order
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["transport"]["kind"] == "mitsuba" and meta["transport"]["spp"] == 16
    names, stack = read_stack_exr(tmp_path / "stack.exr")
    assert stack.shape == (9, 24, 20) and np.isfinite(stack).all() and stack.max() > 0


@pytest.mark.parametrize(
    "args, chosen",
    [
        (["transport.tolerance=0.1"], "analytic"),
        (["target=glyph", "target.glyph=L", "render.spp=4", "transport.max_depth=3"], "mitsuba"),
    ],
)
def test_auto_transport_logs_and_records_its_choice(tmp_path, args, chosen):
    env_cache = {"NLOS_CACHE": str(tmp_path / "cache")}
    os.environ.update(env_cache)
    try:
        proc = run(
            tmp_path / "out", *SMALL, "transport=auto", "noise=none", "pictures=false", *args
        )
    finally:
        os.environ.pop("NLOS_CACHE")
    assert f"transport=auto chose {chosen}" in proc.stdout + proc.stderr
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    assert meta["transport"]["kind"] == chosen and meta["transport"]["auto"]["chosen"] == chosen
    assert meta["config"]["transport"]["kind"] == "auto"  # the user's config, as given
    if chosen == "mitsuba":
        assert meta["target"]["mesh"]["kind"] == "glyph_mesh"
        assert meta["transport"]["background"] == "subtract"
        assert list((tmp_path / "cache" / "meshes").glob("*.facing.ply"))
