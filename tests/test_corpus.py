"""Corpora: format and manifest, per-sample regeneration, determinism over jobs, kill and
resume, validation errors, datasets (2 workers, spot subsets, on-the-fly stream), sweeps and
launchers. Small stacks (16x16 or 48x48 px) keep it fast."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import zarr
from blake3 import blake3
from torch.utils.data import DataLoader

from nlos_learn.data import BasisStream, CorpusDataset, spot_subset
from nlos_render.config import GLYPHS, ConfigError
from nlos_render.corpus.basis import basis_columns
from nlos_render.corpus.config import compose, config_hash
from nlos_render.corpus.manifest import MARKERS, CorpusError
from nlos_render.corpus.reader import Corpus, regenerate
from nlos_render.corpus.sampler import FLOAT16_PEAK, Sampler
from nlos_render.corpus.seeds import split_codes
from nlos_render.corpus.writer import generate
from nlos_render.transport.analytic import AnalyticTransport

SMALL = [
    "corpus=units_small",
    "scene.camera.resolution=[16,16]",
    "corpus.n=24",
    "corpus.shard_size=4",
    "corpus.dtype=float16",
    "corpus.split.test=4",
    "corpus.checksum=sha256",  # what sha256sum checks; the default, blake3: below
    # the corpus machinery on three-bounce light (a corpus with every order, the default:
    # test_interreflection.py::test_a_radiosity_corpus_is_the_render_and_equals_the_stream)
    "transport.orders=0",
]


def small(tmp: Path, *extra: str):
    """SMALL's corpus config; another ``transport=`` group takes SMALL's orders out with it."""
    other = any(e.startswith("transport=") for e in extra)
    base = [o for o in SMALL if not (other and o.startswith("transport."))]
    return compose([*base, f"corpus.basis_cache={tmp / 'basis'}", *extra])


def shard_digests(corpus_dir: Path, algorithm: str = "sha256") -> dict:
    """{file: digest} of every shard file the manifest records with ``algorithm``."""
    m = json.loads((corpus_dir / "manifest.json").read_text())
    files = (f for sh in m["shards"] for f in sh["files"].items())
    return {rel: f[algorithm] for rel, f in files if algorithm in f}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("corpus")
    cfg = small(tmp)
    report = generate(cfg, tmp / "run" / "corpus", overrides=SMALL)
    assert report.complete and report.written == list(range(6))
    return tmp, cfg, tmp / "run" / "corpus"


# ------------------------------------------------------------------------------ format
def test_arrays_shards_and_manifest(corpus):
    tmp, cfg, path = corpus
    g = zarr.open_group(path / "data.zarr", mode="r")
    y = g["y"]
    assert y.shape == (24, 25, 16, 16) and y.dtype == np.float16
    assert y.chunks == (1, 25, 16, 16) and y.shards == (4, 25, 16, 16)
    assert g["f"].shape == (24, 8, 8) and g["y_clean"].shape == y.shape
    assert sorted(os.listdir(path / "data.zarr" / "y" / "c")) == [str(i) for i in range(6)]
    m = json.loads((path / "manifest.json").read_text())
    assert m["complete"] and m["n_shards"] == 6 and m["config_hash"] == config_hash(cfg)
    assert m["overrides"] == SMALL and m["config"]["corpus"]["n"] == 24
    for key in ("mitsuba", "drjit", "torch", "numpy", "zarr"):
        assert key in m["versions"]
    assert set(m["git"]) == {"commit", "dirty"}
    assert (
        m["geometry"]["pixels"]["shape"] == [16, 16] and len(m["geometry"]["target"]["cells"]) == 64
    )
    assert m["composition"]["method"] == "basis" and "linearity" in m["composition"]["how"]
    assert m["split"]["counts"] == {"train": 16, "val": 4, "test": 4}
    # per-shard checksums are those of the files; root attrs mirror the manifest
    for rel, digest in shard_digests(path).items():
        assert hashlib.sha256((path / rel).read_bytes()).hexdigest() == digest
    assert g.attrs["nlos"]["config_hash"] == m["config_hash"]
    assert "shards" not in g.attrs["nlos"]


def test_float16_scale_keeps_values_normal(corpus):
    tmp, cfg, path = corpus
    c = Corpus(path)
    scale, peak = c.scale, c.manifest["normalisation"]["reference_peak"]
    assert scale == 2.0 ** round(np.log2(scale)) and scale == c.group["y"].attrs["scale"]
    assert FLOAT16_PEAK / 2 < peak * scale <= FLOAT16_PEAK
    sampler = Sampler(cfg)
    for i in (0, 7):
        exact = sampler.sample(i).y_clean  # float32 radiance
        stored = c.read_array("y_clean", i)
        big = np.abs(exact) > 1e-3 * peak
        assert np.all(np.abs(stored[big].astype(np.float32)) >= np.finfo(np.float16).tiny)
        rel = np.abs(c.stack(i, clean=True)[big] - exact[big]) / np.abs(exact[big])
        assert rel.max() <= 2.0**-11  # float16 rounding only, no subnormal loss


def test_paper_presets_compose(tmp_path):
    units = compose(["corpus=units_paper"])
    assert (units.corpus.n, list(units.scene.camera.resolution)) == (10_000, [256, 256])
    assert units.target.kind == "units" and units.corpus.split.test == 400
    glyphs = compose(["corpus=glyphs", "transport=mitsuba"])
    assert glyphs.target.kind == "glyph" and glyphs.transport.kind == "mitsuba"
    assert (glyphs.corpus.n, list(glyphs.scene.target.cells)) == (540, [32, 32])
    counts = np.bincount(split_codes(10_000, 400, [4, 1], 0), minlength=3)
    assert counts.tolist() == [7680, 1920, 400]
    codes = split_codes(540, 18, [8, 1], 0, classes=len(GLYPHS))
    assert np.bincount(codes, minlength=3).tolist() == [464, 58, 18]
    test = np.flatnonzero(codes == 2)
    assert sorted(test % 18) == list(range(18))  # one test target per glyph, as in the paper


# ------------------------------------------------------------------------------ samples
def test_regenerate_one_sample_alone(corpus):
    tmp, cfg, path = corpus
    c = Corpus(path)
    for i in (0, 13, 23):
        r = regenerate(path, i, basis_cache=tmp / "basis")
        assert r["y"].tobytes() == c.read_array("y", i).tobytes()
        assert r["y_clean"].tobytes() == c.read_array("y_clean", i).tobytes()
        assert r["f"].tobytes() == c.target(i).tobytes()
        assert r["noise_k"] == c.read_array("noise_k", i)
        assert r["params"]["n_units"] == c.read_array("params/n_units", i)
        assert 5 <= r["params"]["n_units"] <= 20


def test_basis_composition_is_the_transport(corpus):
    tmp, cfg, _ = corpus
    sampler = Sampler(cfg)
    A = AnalyticTransport.from_config(cfg)
    for i in (1, 2):
        s = sampler.sample(i)
        y = A.render(s.f).numpy()
        assert np.allclose(s.y_clean, y, rtol=1e-5, atol=1e-6 * np.abs(y).max())
        assert not np.array_equal(s.y, s.y_clean)  # the noise is there


def test_noise_free_corpus_has_every_shard_file(tmp_path):
    cfg = small(tmp_path, "noise.enabled=false", "corpus.n=8", "corpus.split.test=1")
    generate(cfg, tmp_path / "c")
    c = Corpus(tmp_path / "c", check="sha256")
    assert np.all(c.read_array("noise_k") == 0)  # all fill values, yet its shards exist
    assert np.array_equal(c.read_array("y"), c.read_array("y_clean"))


def test_same_bytes_whatever_the_jobs(corpus, tmp_path):
    tmp, cfg, path = corpus
    other = tmp_path / "corpus"
    for shards in ([5, 1], [0], [2, 3, 4]):  # three "jobs", out of order
        report = generate(cfg, other, overrides=SMALL, shards=shards)
    assert report.complete
    assert shard_digests(other) == shard_digests(path)


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_same_bytes_with_a_pool_of_workers(corpus, tmp_path, method):
    """corpus.workers=2 (forked or spawned processes, shards in any order): the single
    process's bytes, the same manifest, and the run directory name is not changed by the
    execution keys."""
    tmp, _, path = corpus
    cfg = small(tmp, "corpus.workers=2", f"corpus.start_method={method}")
    seen = []
    report = generate(cfg, tmp_path / "corpus", overrides=SMALL, progress=seen.append)
    assert report.complete and report.written == list(range(6)) and sorted(seen) == report.written
    assert shard_digests(tmp_path / "corpus") == shard_digests(path)
    with pytest.raises(ConfigError, match=r"corpus.workers=-1: must be >= 0 \(0: one per CPU"):
        small(tmp, "corpus.workers=-1")
    with pytest.raises(ConfigError, match="corpus.start_method='forkserver'"):
        small(tmp, "corpus.start_method=forkserver")


def test_start_method_forks_only_a_basis_sampler(corpus):
    """auto forks a basis-composed corpus on Linux and spawns a rendering one (Dr.Jit's and
    torch's threads do not survive a fork); fork asked for where it is unsafe fails at once."""
    from types import SimpleNamespace

    from nlos_render.corpus.writer import start_method

    tmp, cfg, _ = corpus
    basis, render = SimpleNamespace(compose="basis"), SimpleNamespace(compose="render")
    linux = sys.platform.startswith("linux")
    assert start_method(cfg, basis) == ("fork" if linux else "spawn")
    assert start_method(cfg, render) == "spawn"
    assert start_method(small(tmp, "corpus.start_method=spawn"), basis) == "spawn"
    with pytest.raises(ConfigError, match="corpus.start_method='fork'"):
        start_method(small(tmp, "corpus.start_method=fork"), render)


def test_glyph_corpus_analytic(tmp_path):
    cfg = compose(
        [
            "corpus=glyphs",
            "corpus.n=4",
            "corpus.shard_size=2",
            "corpus.split.test=1",
            "scene.camera.resolution=[16,16]",
            "scene.scan.grid=[3,3]",
            f"corpus.basis_cache={tmp_path / 'basis'}",
            "transport.orders=0",  # as _glyph_small
        ]
    )
    generate(cfg, tmp_path / "c")
    c = Corpus(tmp_path / "c")
    assert c.read_array("params/glyph").tolist() == [0, 1, 2, 3]
    f = c.target(3)
    assert f.shape == (32, 32) and np.any((f > 0) & (f < 1))  # area coverage
    rot = c.read_array("params/rotation")
    assert np.all((rot >= -15) & (rot <= 15)) and len(set(rot.tolist())) == 4
    # the per-sample render agrees with the basis composition
    render = Sampler(compose([*_glyph_small(tmp_path), "corpus.compose=render"]))
    basis = Sampler(cfg)
    assert render.compose == "render" and basis.compose == "basis"
    a, b = render.sample(2).y_clean, basis.sample(2).y_clean
    assert np.allclose(a, b, rtol=1e-4, atol=1e-6 * np.abs(b).max())
    assert GLYPHS[2] == "2"


def _glyph_small(tmp):
    return [
        "corpus=glyphs",
        "corpus.n=4",
        "corpus.shard_size=2",
        "corpus.split.test=1",
        "scene.camera.resolution=[16,16]",
        "scene.scan.grid=[3,3]",
        f"corpus.basis_cache={tmp / 'basis'}",
        "transport.orders=0",  # a glyph raster's mechanics, on three-bounce light (a 32 x 32
        # raster with every order builds a 4096-node exchange: 4x the suite's time for this)
    ]


# ------------------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    "override, key",
    [
        ("corpus.dtype=float8", "corpus.dtype"),
        ("corpus.n=0", "corpus.n"),
        ("corpus.split.test=99", "corpus.split.test"),
        ("corpus.job=6", "corpus.job"),
        ("corpus.augment.rotation=[10,-10]", "corpus.augment.rotation"),
        ("target=pattern", "target.kind"),
    ],
)
def test_bad_corpus_values(tmp_path, override, key):
    with pytest.raises(ConfigError) as err:
        small(tmp_path, override)
    assert str(err.value).startswith(key) and "\n" not in str(err.value)


def test_basis_needs_analytic(tmp_path):
    with pytest.raises(ConfigError, match="corpus.compose"):
        compose(["corpus=glyphs", "transport=mitsuba", "corpus.compose=basis"])


def _copy(path: Path, tmp: Path) -> Path:
    dst = tmp / "copy"
    shutil.copytree(path, dst)
    return dst


def _one_line(err) -> str:
    msg = str(err.value)
    assert "\n" not in msg
    return msg


def test_truncated_and_corrupt_shards(corpus, tmp_path):
    tmp, cfg, path = corpus
    dst = _copy(path, tmp_path)
    shard = dst / "data.zarr" / "y" / "c" / "2" / "0" / "0" / "0"
    good = shard.read_bytes()
    shard.write_bytes(good[: len(good) // 2])  # truncated
    with pytest.raises(CorpusError) as err:
        Corpus(dst)
    assert "shard 2" in _one_line(err) and "truncated" in str(err.value)
    with pytest.raises(CorpusError) as err:  # resuming stops, overwrites nothing
        generate(cfg, dst)
    assert "corpus.repair=true" in _one_line(err)
    assert shard.read_bytes() == good[: len(good) // 2]
    # same size, one byte changed: the sha256 check names it, a read fails its crc32c
    bad = bytearray(good)
    bad[100] ^= 0xFF
    shard.write_bytes(bytes(bad))
    with pytest.raises(CorpusError) as err:
        Corpus(dst, check="sha256")
    assert "shard 2" in _one_line(err) and "sha256" in str(err.value)
    with pytest.raises(CorpusError) as err:
        Corpus(dst).stack(8)
    assert "cannot read y[8]" in _one_line(err)
    split_file = dst / "data.zarr" / "split" / "c" / "0"
    split_bytes = split_file.read_bytes()
    split_file.write_bytes(split_bytes[:-1] + bytes([split_bytes[-1] ^ 1]))
    with pytest.raises(CorpusError, match="seed/split: data.zarr/split/c/0 fails its sha256"):
        Corpus(dst, check="sha256")
    split_file.write_bytes(split_bytes)
    # repair regenerates exactly the original bytes
    report = generate(
        compose([*SMALL, f"corpus.basis_cache={tmp / 'basis'}", "corpus.repair=true"]), dst
    )
    assert report.repaired == [2] and shard.read_bytes() == good
    Corpus(dst, check="sha256")


def test_blake3_checksums_and_a_resume_with_sha256(corpus, tmp_path):
    """corpus.checksum=blake3: the same data bytes as sha256's, every file's entry the blake3
    of its bytes (blake3 itself, as b3sum prints it); a corrupt byte fails it; a corpus
    started with blake3 and resumed with sha256 keeps each shard's own entries, all checked."""
    from blake3 import blake3

    tmp, cfg, path = corpus
    dst = tmp_path / "b3"
    generate(small(tmp, "corpus.checksum=blake3"), dst)
    m = json.loads((dst / "manifest.json").read_text())
    entries = {rel: f for sh in m["shards"] for rel, f in sh["files"].items()} | m["files"]
    assert entries and all(set(e) == {"blake3", "bytes"} for e in entries.values())
    for rel, e in entries.items():
        data = (dst / rel).read_bytes()
        assert e == {"blake3": blake3(data).hexdigest(), "bytes": len(data)}
        assert data == (path / rel).read_bytes()  # sha256's corpus: the same files
    Corpus(dst, check="checksum")
    shard = dst / "data.zarr" / "y" / "c" / "1" / "0" / "0" / "0"
    good = shard.read_bytes()
    shard.write_bytes(good[:50] + bytes([good[50] ^ 1]) + good[51:])
    with pytest.raises(CorpusError, match="shard 1: data.zarr/y/c/1/0/0/0 fails its blake3"):
        Corpus(dst, check="checksum")
    shard.write_bytes(good)
    mixed = tmp_path / "mixed"
    generate(small(tmp, "corpus.checksum=blake3"), mixed, shards=[0, 1, 2])
    generate(small(tmp, "corpus.checksum=sha256"), mixed)  # verifies 0-2, writes 3-5
    shards = json.loads((mixed / "manifest.json").read_text())["shards"]
    kinds = [{next(k for k in f if k != "bytes") for f in sh["files"].values()} for sh in shards]
    assert kinds == [{"blake3"}] * 3 + [{"sha256"}] * 3
    Corpus(mixed, check="checksum")
    resumed = shard_digests(mixed, "sha256")  # shards 3-5: sha256's corpus's digests
    assert resumed == {rel: d for rel, d in shard_digests(path).items() if rel in resumed}
    with pytest.raises(ConfigError, match="corpus.checksum='md5': choose one of"):
        small(tmp, "corpus.checksum=md5")


def test_manifest_of_another_config_or_version(corpus, tmp_path):
    tmp, cfg, path = corpus
    dst = _copy(path, tmp_path)
    before = {p: p.stat().st_mtime_ns for p in dst.rglob("*") if p.is_file()}
    with pytest.raises(CorpusError) as err:
        generate(small(tmp, "noise.snr_db=20"), dst)
    assert "noise.snr_db" in _one_line(err) and "nothing was overwritten" in str(err.value)
    manifest = json.loads((dst / "manifest.json").read_text())
    manifest["format_version"] = 99
    (dst / "manifest.json").write_text(json.dumps(manifest))
    for call in (lambda: Corpus(dst), lambda: generate(cfg, dst)):
        with pytest.raises(CorpusError) as err:
            call()
        assert "v99" in _one_line(err)
    after = {p: p.stat().st_mtime_ns for p in dst.rglob("*") if p.is_file()}
    del before[dst / "manifest.json"], after[dst / "manifest.json"]
    assert before == after


def test_basis_cache_checked(corpus, tmp_path):
    tmp, cfg, path = corpus
    cache = tmp_path / "basis"
    shutil.copytree(tmp / "basis", cache)
    (npy,) = cache.glob("*.npy")
    good = npy.read_bytes()
    npy.write_bytes(good[:-4] + b"\0\0\0\0")  # damaged: recomputed, same bytes as before
    _, info = basis_columns(cfg, cache)
    assert not info["cached"] and npy.read_bytes() == good
    # a consistent but different basis (another machine's bits) cannot extend the corpus
    npy.write_bytes(good[:-4] + b"\0\0\0\0")
    side = npy.with_suffix(".json")
    meta = json.loads(side.read_text())
    meta["sha256"] = hashlib.sha256(npy.read_bytes()).hexdigest()
    meta["blake3"] = blake3(npy.read_bytes()).hexdigest()
    side.write_text(json.dumps(meta))
    with pytest.raises(CorpusError) as err:
        generate(small(tmp, f"corpus.basis_cache={cache}"), _copy(path, tmp_path))
    assert "not the one the corpus was started with" in _one_line(err)


def test_basis_cache_of_sha256_only_is_checked_then_gains_blake3(corpus, tmp_path, monkeypatch):
    """A sidecar written before blake3 (sha256 only) is checked by its sha256, damage found,
    and gains the file's blake3, which later loads check (a cache it may not write to keeps
    its sidecar); both are the file's own digests."""
    import nlos_render.corpus.basis as corpus_module

    tmp, cfg, _ = corpus
    cache = tmp_path / "basis"
    shutil.copytree(tmp / "basis", cache)
    (npy,) = cache.glob("*.npy")
    side = npy.with_suffix(".json")
    meta = json.loads(side.read_text())
    assert meta["blake3"] == blake3(npy.read_bytes()).hexdigest()
    assert meta["sha256"] == hashlib.sha256(npy.read_bytes()).hexdigest()
    old = {k: v for k, v in meta.items() if k != "blake3"}
    side.write_text(json.dumps(old))
    assert basis_columns(cfg, cache)[1]["cached"]
    assert json.loads(side.read_text()) == meta
    side.write_text(json.dumps(old))
    with monkeypatch.context() as m:  # a cache it may not write to is read as it is
        m.setattr(corpus_module.io, "write_json", _read_only)
        assert basis_columns(cfg, cache)[1]["cached"]
    assert json.loads(side.read_text()) == old
    good = npy.read_bytes()
    npy.write_bytes(good[:-4] + b"\0\0\0\0")  # damaged under a sha256-only sidecar
    _, info = basis_columns(cfg, cache)
    assert not info["cached"] and npy.read_bytes() == good


def _read_only(path, *args, **kw):
    raise PermissionError(13, "Permission denied", str(path))


def test_basis_hashed_once_while_unchanged(corpus, tmp_path, monkeypatch):
    """A cache file verified once (in this process, or by the parent that started a worker:
    corpus.VERIFIED) is not hashed again while unchanged; one rewritten in place, the same
    size, is hashed anew and its damage found."""
    import nlos_render.corpus.basis as corpus_module

    tmp, cfg, _ = corpus
    cache = tmp_path / "basis"
    shutil.copytree(tmp / "basis", cache)
    hashed, real = [], corpus_module.file_digest

    def counted(p, algorithm="sha256"):
        hashed.append(p)
        return real(p, algorithm)

    monkeypatch.setattr(corpus_module, "file_digest", counted)
    for _ in range(3):
        assert basis_columns(cfg, cache)[1]["cached"]
    (npy,) = cache.glob("*.npy")
    assert hashed == [npy]
    good = npy.read_bytes()
    npy.write_bytes(good[:-4] + b"\0\0\0\0")
    _, info = basis_columns(cfg, cache)
    assert not info["cached"] and npy.read_bytes() == good


# ------------------------------------------------------------------------------ CLI
def cli(*args: str, mode: str = "run", timeout: int = 300, **popen):
    env = {**os.environ, "HYDRA_FULL_ERROR": "0", "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "nlos_render.cli.generate", *args]
    if popen:
        return subprocess.Popen(cmd, env=env, **popen)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)


KILL = [
    "corpus=units_small",
    "scene.camera.resolution=[48,48]",
    "corpus.n=64",
    "corpus.shard_size=4",
    "corpus.dtype=float16",
    "corpus.split.test=8",
    "transport.orders=0",  # as SMALL
]


# spawned workers: their pool's bytes are tested in make test (test_same_bytes_with_a_pool_of_
# workers), their death with a killed parent only in make test-all (16 s)
@pytest.mark.parametrize("workers", ["1", "2", pytest.param("2 spawn", marks=pytest.mark.slow)])
def test_kill_mid_way_then_resume(tmp_path, workers):
    """SIGKILL mid-way (with a worker pool, forked or spawned, the workers die with their
    parent), then the same command resumes: done shards untouched, the bytes of an
    uninterrupted run."""
    run_dir = tmp_path / "run"
    cache = f"corpus.basis_cache={tmp_path / 'basis'}"
    workers, _, method = workers.partition(" ")
    proc = cli(
        *KILL,
        cache,
        f"corpus.workers={workers}",
        f"corpus.start_method={method or 'auto'}",
        f"hydra.run.dir={run_dir}",
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    markers = run_dir / "corpus" / "shards"
    deadline = time.monotonic() + 120
    while not (markers.is_dir() and any(markers.glob(MARKERS))):
        assert proc.poll() is None and time.monotonic() < deadline, "no shard landed"
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in markers.glob(MARKERS)}
    assert 1 <= len(done) < 16, "the kill should land mid-way"
    with pytest.raises(CorpusError, match="incomplete"):
        Corpus(run_dir / "corpus")
    time.sleep(0.5)  # a worker that outlived its parent would land a shard by now
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in markers.glob(MARKERS)} == done
    resumed = cli(*KILL, cache, f"corpus.workers={workers}", f"hydra.run.dir={run_dir}")
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(done)} already done" in resumed.stdout
    for name, (content, mtime) in done.items():  # finished shards were not redone
        p = markers / name
        assert p.read_bytes() == content and p.stat().st_mtime_ns == mtime
    assert len(list(markers.glob(MARKERS))) == 16
    Corpus(run_dir / "corpus", check="sha256")
    assert not list((run_dir / "corpus").rglob("*.partial"))  # no half-written leftovers
    # the same bytes as an uninterrupted generation
    ref = tmp_path / "ref"
    generate(compose([*KILL, cache]), ref)
    assert shard_digests(run_dir / "corpus") == shard_digests(ref)


def test_cli_errors_one_line_nothing_written(corpus, tmp_path):
    tmp, cfg, path = corpus
    proc = cli(*SMALL, "corpus.dtype=int8", f"hydra.run.dir={tmp_path / 'bad'}")
    assert proc.returncode == 2 and not (tmp_path / "bad").exists()
    assert proc.stderr.strip().splitlines() == [
        "nlos-generate: invalid config: corpus.dtype='int8': choose one of ['float16', 'float32']"
    ]
    run_dir = tmp_path / "existing"
    shutil.copytree(path.parent, run_dir, ignore=shutil.ignore_patterns(".hydra"))
    before = (run_dir / "corpus" / "manifest.json").read_bytes()
    proc = cli(*SMALL, "seed=9", f"hydra.run.dir={run_dir}")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "seed: corpus has 0, config has 9" in lines[0]
    assert (run_dir / "corpus" / "manifest.json").read_bytes() == before
    assert not (run_dir / ".hydra").exists()  # failed before Hydra wrote anything


def test_sweep_summary_and_shared_basis(tmp_path):
    sweep = tmp_path / "sweep"
    proc = cli(
        "-m",
        *[o for o in SMALL if not o.startswith("corpus.n=")],
        "corpus.n=8",
        f"corpus.basis_cache={tmp_path / 'basis'}",
        "noise.snr_db=10,20",
        "scene.target.distance=0.5,0.6",
        f"hydra.sweep.dir={sweep}",
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((sweep / "summary.json").read_text())
    assert summary["varying_keys"] == ["noise.snr_db", "scene.target.distance"]
    assert len(summary["corpora"]) == 4 and all(c["complete"] for c in summary["corpora"])
    for c in summary["corpora"]:
        run_dir = sweep / Path(c["path"]).parent
        assert (run_dir / ".hydra" / "overrides.yaml").is_file()
        assert c["n"] == 8 and c["bytes"] > 0
    assert {
        (c["values"]["noise.snr_db"], c["values"]["scene.target.distance"])
        for c in summary["corpora"]
    } == {(10.0, 0.5), (10.0, 0.6), (20.0, 0.5), (20.0, 0.6)}
    # noise-only variations share a basis: two geometries -> two bases, computed once each
    assert len(list((tmp_path / "basis").glob("*.npy"))) == 2
    assert proc.stdout.count("basis computed") == 2
    assert proc.stdout.count("basis from cache") == 2


def test_joblib_launcher_shards_same_bytes(corpus, tmp_path):
    tmp, cfg, path = corpus
    sweep = tmp_path / "sweep"
    proc = cli(
        "-m",
        *SMALL,
        f"corpus.basis_cache={tmp / 'basis'}",
        "corpus.job=range(0,2)",
        "corpus.shards_per_job=3",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={sweep}",
    )
    assert proc.returncode == 0, proc.stderr
    corpus_dir = next(sweep.glob("*/corpus"))
    assert sorted(p.name for p in (corpus_dir.parent / ".hydra").iterdir()) == [
        "job-0",
        "job-1",
    ]
    assert shard_digests(corpus_dir) == shard_digests(path)


def test_slurm_launcher_config_composes():
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from nlos_render.corpus.config import CONF_DIR, register_generate_configs

    register_generate_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(version_base="1.3", config_dir=CONF_DIR):
        cfg = hydra_compose(
            config_name="generate",
            overrides=["corpus=units_paper", "hydra/launcher=slurm", "corpus.job=0"],
            return_hydra_config=True,
        )
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher")
    assert launcher.array_parallelism == 256 and launcher.cpus_per_task == 2
    GlobalHydra.instance().clear()


# ------------------------------------------------------------------------------ datasets
def test_dataset_layout_and_two_workers(corpus):
    tmp, cfg, path = corpus
    ds = CorpusDataset(path, split="train")
    assert len(ds) == 16
    x, f = ds[0]
    assert x.shape == (75, 16, 16) and f.shape == (1, 8, 8) and x.dtype == torch.float32
    i = int(ds.index[0])
    c = Corpus(path)
    peak = c.manifest["normalisation"]["reference_peak"]
    assert torch.allclose(x[0::3], torch.from_numpy(c.stack(i)) / peak, rtol=1e-6, atol=0)
    spots = np.array(c.manifest["stack"]["spots"])[:, :2]
    lo, hi = spots.min(0), spots.max(0)
    want = (spots - (lo + hi) / 2) / ((hi - lo) / 2)
    assert np.allclose(x[1::3, 0, 0].numpy(), want[:, 0]) and torch.all(
        x[1::3].amin((1, 2)) == x[1::3].amax((1, 2))
    )
    assert np.allclose(x[2::3, 5, 7].numpy(), want[:, 1])
    serial = torch.cat([ds[k][0][None] for k in range(len(ds))])
    loaded = torch.cat([b[0] for b in DataLoader(ds, batch_size=4, num_workers=2)])
    assert torch.equal(serial, loaded)
    assert len(CorpusDataset(path, split="test")) == 4


def test_spot_subsets_are_the_papers(corpus):
    tmp, cfg, path = corpus
    grid = Corpus(path).manifest["stack"]["spot_grid"]  # paper scan order, 5x5
    assert spot_subset(grid, "1").tolist() == [12]  # position 13
    assert spot_subset(grid, "3x3").tolist() == [0, 2, 4, 10, 12, 14, 20, 22, 24]
    assert spot_subset(grid, "all").tolist() == spot_subset(grid, "5x5").tolist() == list(range(25))
    x, _ = CorpusDataset(path, spots="3x3", layout="stack")[0]
    assert x.shape == (9, 16, 16)
    with pytest.raises(ValueError, match="spots"):
        spot_subset(grid, [25])


def test_stream_equals_materialised(corpus):
    tmp, cfg, path = corpus
    ds = CorpusDataset(path, split=None, spots="3x3")
    stream = BasisStream.from_corpus(path, spots="3x3", basis_cache=tmp / "basis")
    assert len(stream) == 24
    for i in (0, 9, 23):
        xs, fs = stream[i]
        xd, fd = ds[i]
        assert torch.equal(xs, xd) and torch.equal(fs, fd)
    loaded = next(iter(DataLoader(stream, batch_size=4, num_workers=2)))[0]
    assert torch.equal(loaded, torch.stack([ds[k][0] for k in range(4)]))


def test_paper_loader_puts_the_planes_back(corpus):
    """The trainer's loader (workers send the images only) gives the paper-layout batches a
    plain DataLoader gives, value for value: a corpus and a stream, through Subsets, with and
    without workers, shuffled by one generator; other datasets pass through unchanged."""
    from torch.utils.data import Subset, TensorDataset

    from nlos_learn.data import PaperLoader, without_planes

    tmp, cfg, path = corpus
    stream = BasisStream.from_corpus(path, spots="3x3", basis_cache=tmp / "basis")
    for ds in (
        CorpusDataset(path, split="train"),
        Subset(Subset(stream, range(3, 20)), [0, 5, 9, 2, 11]),
    ):
        lean, coords = without_planes(ds)
        assert lean[0][0].shape[0] * 3 == ds[0][0].shape[0] and coords.shape[1] == 2
        assert ds[0][0].shape[0] == 3 * len(coords)  # the dataset itself is unchanged
        for workers in (0, 2):
            kw = dict(batch_size=2, num_workers=workers, shuffle=True)
            want = list(DataLoader(ds, generator=torch.Generator().manual_seed(1), **kw))
            got = list(PaperLoader(ds, generator=torch.Generator().manual_seed(1), **kw))
            assert len(got) == len(want)
            for (xg, fg), (xw, fw) in zip(got, want, strict=True):
                assert torch.equal(xg, xw) and torch.equal(fg, fw)
    other = TensorDataset(torch.arange(6.0).view(6, 1), torch.zeros(6, 1))
    assert without_planes(other) == (other, None)
    assert torch.equal(next(iter(PaperLoader(other, batch_size=6)))[0], other.tensors[0])
    stack = CorpusDataset(path, split="train", layout="stack")
    assert without_planes(stack)[1] is None


@pytest.mark.slow
def test_mitsuba_glyph_corpus_dispatch_and_regenerate(tmp_path):
    """Path-traced corpus through pipeline.make_transport (slow: Mitsuba start-up)."""
    cfg = compose(
        [
            *(
                o
                for o in _glyph_small(tmp_path)
                if not o.startswith(("corpus.basis", "transport."))
            ),
            "transport=mitsuba",
            "corpus.n=2",
            "corpus.shard_size=1",
            "render.spp=4",
        ]
    )
    generate(cfg, tmp_path / "c")
    c = Corpus(tmp_path / "c", check="sha256")
    m = c.manifest
    assert m["composition"]["method"] == "render" and m["mitsuba"]["spp"] == 4
    assert m["mitsuba"]["estimator"] == "targeted" and m["mitsuba"]["variant"]
    r = regenerate(tmp_path / "c", 1)
    assert r["y"].tobytes() == c.read_array("y", 1).tobytes()


def test_path_traced_unit_corpus_composes_from_a_path_traced_basis(tmp_path):
    """transport=mitsuba (targeted, linear in f): the basis is rendered once, one pass per cell,
    and every sample is its superposition: y_clean = sum_j f_j A_j exactly."""
    cfg = small(
        tmp_path,
        "transport=mitsuba",
        "render.spp=4",
        "scene.scan.grid=[2,2]",
        "corpus.n=4",
        "corpus.store_clean=true",
        "corpus.dtype=float32",
        "noise=none",
    )
    generate(cfg, tmp_path / "c")
    c = Corpus(tmp_path / "c", check="sha256")
    comp = c.manifest["composition"]
    assert comp["method"] == "basis" and comp["basis_transport"] == "mitsuba"
    cols = np.load(next((tmp_path / "basis").glob("*.npy")))  # (J, L*H*W)
    for i in range(4):
        f = c.target(i).reshape(-1).astype(np.float64)
        expect = (f @ cols.astype(np.float64)).reshape(c.stack(i, clean=True).shape)
        np.testing.assert_allclose(c.stack(i, clean=True), expect, rtol=1e-5, atol=1e-12)
