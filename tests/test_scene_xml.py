"""nlos-render export=xml: the exported Mitsuba scenes load with stock Mitsuba, render (stock
``path``, one file per spot) what ``transport=mitsuba transport.estimator=path`` renders, are
the same bytes for the same config, and scenes/ holds them current."""

from __future__ import annotations

import filecmp
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import small_cfg

from nlos_render.config import ConfigError
from nlos_render.mitsuba.scene_xml import export
from nlos_render.mitsuba.transport import MitsubaTransport
from nlos_render.mitsuba.variant import mitsuba
from nlos_render.pipeline import STREAM_TARGET, rng_for
from nlos_render.scene.targets import make_target
from nlos_render.transport.crosscheck import paired_agreement

ROOT = Path(__file__).resolve().parents[1]
SCENE = {"scene.scan.grid": [2, 2], "scene.camera.resolution": [16, 16]}
EXPORT = "nlos_render.mitsuba.scene_xml"  # the exporter module
SCENES = {"paper": ["scene=paper"], "close_range": ["scene=close_range"]}  # make scenes


def xml_stack(directory: Path, spots: int, spp: int, seed: int) -> np.ndarray:
    """(L, H, W): spot_NNN.xml rendered by stock Mitsuba (mi.load_file, its path integrator)."""
    mi = mitsuba()
    out = []
    for l in range(spots):
        scene = mi.load_file(str(directory / f"spot_{l:03d}.xml"), spp=spp, seed=seed + l)
        out.append(np.array(mi.render(scene), dtype=np.float64)[..., 0])
    return np.stack(out)


@pytest.fixture(scope="module", params=["point", "diffraction"])
def exported(request, tmp_path_factory):
    """(config, export dir) with a point spot (uniform emitter) and the diffraction-blurred
    spot (a raw radiance bitmap per spot)."""
    cfg = small_cfg(**SCENE, **{"scene.laser.profile": request.param})
    out = tmp_path_factory.mktemp("xml") / "scene"
    export(cfg, out)
    return cfg, out


def test_exported_xml_renders_what_nlos_render_path_traces(exported):
    """Paired renders (independent seeds): the per-pixel mean difference is within its
    Monte Carlo error (Bonferroni over all pixels), the pooled sum has zero mean and the NMSE
    is that of the noise; the same test tells a target with every cell flipped apart."""
    cfg, out = exported
    f = make_target(cfg, rng_for(cfg.seed, STREAM_TARGET)).reshape(-1)
    mt = MitsubaTransport.from_config(cfg, spp=128, estimator="path")
    K, L = 8, 4
    xml = np.stack([xml_stack(out, L, 128, 1000 + 10 * k) for k in range(K)])
    ours = np.stack([mt.render(f, seed=2000 + 10 * k) for k in range(K)]).astype(np.float64)
    same = paired_agreement(xml, ours)
    assert same.passed, str(same)
    other = np.where(f > 0, 0.0, 1.0)  # every cell flipped
    theirs = np.stack([mt.render(other, seed=3000 + 10 * k) for k in range(K)])
    apart = paired_agreement(xml, theirs)
    assert not apart.passed, str(apart)


def test_scene_xml_sums_the_spots(exported):
    """scene.xml (every spot emitting) renders the sum of the per-spot images: its total
    power within 5 sd (the spread of four independent per-spot sums) of theirs."""
    cfg, out = exported
    mi = mitsuba()
    total = np.array(mi.render(mi.load_file(str(out / "scene.xml"), spp=512, seed=7)))[..., 0]
    parts = [xml_stack(out, 4, 512, 100 + 10 * k).sum(0) for k in range(4)]
    ratio = total.sum() / np.mean([p.sum() for p in parts])
    spread = np.std([p.sum() for p in parts], ddof=1) / np.mean([p.sum() for p in parts])
    assert abs(ratio - 1) < 5 * spread + 1e-3, (ratio, spread)


def test_same_config_same_bytes(exported, tmp_path):
    cfg, out = exported
    again = tmp_path / "again"
    export(cfg, again)
    cmp = filecmp.dircmp(out, again)
    assert not cmp.diff_files and not cmp.left_only and not cmp.right_only
    for sub in (p for p in out.iterdir() if p.is_dir()):  # meshes/, textures/ (bitmap spots)
        names = sorted(p.name for p in sub.iterdir())
        assert filecmp.cmpfiles(sub, again / sub.name, names, shallow=False)[1] == []


def test_specular_target_is_refused(tmp_path):
    cfg = small_cfg(**SCENE, **{"scene.target.specular": 0.1})
    with pytest.raises(ConfigError, match="scene.target.specular=0.1: export=xml"):
        export(cfg, tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_bad_export_value_names_the_key():
    from nlos_render.config import load

    with pytest.raises(ConfigError, match=r"^export='obj': choose one of \['none', 'xml'\]"):
        load(export="obj")


NUMBER = re.compile(r"-?\d+\.?\d*(?:e[-+]?\d+)?")


def same_content(a: Path, b: Path) -> bool:
    """Two exported files hold the same scene: XML equal up to the numbers, which agree to
    float32 resolution (another CPU's numpy may round a transcendental differently in the
    last bit: a byte comparison would test the CPU, not the export); bitmaps to 1e-6
    relative; meshes vertex by vertex."""
    if a.suffix == ".xml":
        ta, tb = a.read_text(), b.read_text()
        if NUMBER.sub("#", ta) != NUMBER.sub("#", tb):
            return False
        na = np.array([float(x) for x in NUMBER.findall(ta)])
        nb = np.array([float(x) for x in NUMBER.findall(tb)])
        return np.allclose(na, nb, rtol=1e-6, atol=1e-9)
    if a.suffix == ".exr":
        mi = mitsuba()
        ia, ib = (np.array(mi.Bitmap(str(p)), dtype=np.float64) for p in (a, b))
        return ia.shape == ib.shape and np.allclose(ia, ib, rtol=1e-6, atol=0)
    if a.suffix == ".ply":
        import trimesh

        ma, mb = (trimesh.load(str(p), process=False) for p in (a, b))
        return np.array_equal(ma.faces, mb.faces) and np.allclose(
            ma.vertices, mb.vertices, rtol=0, atol=1e-9
        )
    return a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scenes_directory_is_current(name, tmp_path):
    """scenes/<name> holds what a fresh export writes (`make scenes` rewrites it)."""
    cmd = [
        sys.executable,
        "-m",
        "nlos_render.mitsuba.scene_xml",
        str(tmp_path / name),
        *SCENES[name],
    ]
    subprocess.run(cmd, check=True, capture_output=True)
    shipped = ROOT / "scenes" / name
    fresh = tmp_path / name
    files = sorted(p.relative_to(fresh) for p in fresh.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(shipped) for p in shipped.rglob("*") if p.is_file())
    for rel in files:
        assert same_content(shipped / rel, fresh / rel), (
            f"scenes/{name}/{rel} is stale: run `make scenes`"
        )


def test_stale_scene_files_are_told_apart(tmp_path):
    """same_content fails a changed number, a changed word and a changed bitmap."""
    cmd = [
        sys.executable,
        "-m",
        "nlos_render.mitsuba.scene_xml",
        str(tmp_path / "a"),
        "scene=paper",
    ]
    subprocess.run(cmd, check=True, capture_output=True)
    common = tmp_path / "a" / "common.xml"
    text = common.read_text()
    assert same_content(common, common)
    for old, new in (('value="0.8"', 'value="0.7"'), ('type="box"', 'type="gaussian"')):
        other = tmp_path / "other.xml"
        other.write_text(text.replace(old, new, 1))
        assert not same_content(common, other), old
    mi = mitsuba()
    exr = tmp_path / "a" / "textures" / "spot_000.exr"
    img = np.array(mi.Bitmap(str(exr)), dtype=np.float32)
    mi.Bitmap(img * np.float32(1.001)).write(str(tmp_path / "b.exr"))
    assert not same_content(exr, tmp_path / "b.exr")
