"""`site build` / `scenario show` / `plan` under bad inputs, failures and kills mid-write."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from faults_harness import assert_clean_error, cli, leftovers, run_killed, snapshot

from quadinspect.terrain.heightmap_import import save_png16
from quadinspect.terrain.site import load_site


@pytest.fixture(scope="module")
def built_site(tmp_path_factory) -> Path:
    """A small procedural site, built once; tests copy it."""
    from quadinspect.cli import main

    d = tmp_path_factory.mktemp("site") / "S"
    assert main(["site", "build", "--size", "20", "--out", str(d)]) == 0
    return d


@pytest.fixture
def site(built_site, tmp_path) -> Path:
    import shutil

    d = tmp_path / "S"
    shutil.copytree(built_site, d)
    return d


# ----------------------------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["--size", "1"], ["--size", "too small"]),
        (["--size", "0.2"], ["--size", "too small"]),
        (["--size", "0"], ["--size", "> 0"]),
        (["--size", "-5"], ["--size", "> 0"]),
        (["--size", "1000000"], ["exceeds"]),
        (["--size", "20", "--resolution", "0"], ["--resolution", "> 0"]),
        (["--size", "20", "--resolution", "-0.1"], ["--resolution"]),
        (["--size", "20.05"], ["whole number"]),
        (["--friction", "0"], ["--friction", "> 0"]),
        (["--friction", "-1"], ["--friction"]),
        (["--friction", "100"], ["--friction", "≤"]),
        (["--friction", "nan"], ["--friction", "finite"]),
        (["--friction", "1e39"], ["--friction", "float32"]),
        (["--seed", "-1"], ["--seed"]),
        (["--heightmap"], ["--heightmap", "at least one value"]),
        (["--elevation-range", "0", "1"], ["--heightmap"]),
    ],
)
def test_site_build_refuses_bad_arguments(args, needles, tmp_path, capsys):
    rc, out, err = cli(["site", "build", "--out", tmp_path / "S", *args], capsys)
    assert_clean_error(rc, err, *needles)
    assert not (tmp_path / "S").exists()


def _map(tmp_path: Path, name: str, data) -> Path:
    p = tmp_path / name
    if isinstance(data, bytes):
        p.write_bytes(data)
    else:
        np.save(p, data)
    return p


@pytest.mark.parametrize(
    ("name", "data", "extra", "needles"),
    [
        ("nan.npy", np.full((20, 20), np.nan), [], ["nan.npy", "NaN"]),
        ("line.npy", np.zeros(20), [], ["line.npy", "2D"]),
        ("ints.npy", np.zeros((20, 20), dtype=np.int32), [], ["ints.npy", "float"]),
        ("huge.npy", np.full((20, 20), 1e39), [], ["float32"]),
        ("inf.npy", np.full((20, 20), np.inf), [], ["inf.npy", "NaN/Inf"]),
        ("garbage.npy", b"not an array at all", [], ["garbage.npy", "not a readable"]),
        ("tiny.npy", np.zeros((1, 5)), [], ["tiny.npy", "2×2"]),
        ("map.txt", b"1 2 3", [], ["map.txt", "unsupported"]),
        ("missing.npy", None, [], ["missing.npy", "not found"]),
        ("flat.npy", np.zeros((20, 20)), ["--elevation-range", "1", "0"], ["max > min"]),
    ],
)
def test_site_build_refuses_bad_height_maps(name, data, extra, needles, tmp_path, capsys):
    path = tmp_path / name if data is None else _map(tmp_path, name, data)
    rc, out, err = cli(["site", "build", "--heightmap", path, "--out", tmp_path / "S", *extra], capsys)
    assert_clean_error(rc, err, *needles)
    assert not (tmp_path / "S").exists()


def test_png_height_map_needs_16_bits_and_a_range(tmp_path, capsys):
    from PIL import Image

    Image.fromarray(np.zeros((20, 20), dtype=np.uint8)).save(tmp_path / "m8.png")
    rc, out, err = cli(["site", "build", "--heightmap", tmp_path / "m8.png", "--out", tmp_path / "S",
                        "--elevation-range", "0", "1"], capsys)  # fmt: skip
    assert_clean_error(rc, err, "m8.png", "16-bit")
    save_png16(tmp_path / "m16.png", np.zeros((20, 20)), (0.0, 1.0))
    rc, out, err = cli(["site", "build", "--heightmap", tmp_path / "m16.png", "--out", tmp_path / "S"], capsys)
    assert_clean_error(rc, err, "m16.png", "--elevation-range")


def test_tiles_with_different_rows_are_refused(tmp_path, capsys):
    a, b = _map(tmp_path, "a.npy", np.zeros((20, 20))), _map(tmp_path, "b.npy", np.zeros((21, 20)))
    rc, out, err = cli(["site", "build", "--heightmap", a, b, "--out", tmp_path / "S"], capsys)
    assert_clean_error(rc, err, "same number of rows")


def test_a_constant_height_map_builds_with_its_figure(tmp_path, capsys):
    flat = _map(tmp_path, "flat.npy", np.full((30, 30), 1.5))
    rc, out, err = cli(["site", "build", "--heightmap", flat, "--out", tmp_path / "S"], capsys)
    assert rc == 0, err
    assert {"site.json", "heightmap.npy", "site.png"} <= set(snapshot(tmp_path / "S"))
    meta = json.loads((tmp_path / "S" / "site.json").read_text())
    assert meta["elevation_min_m"] == meta["elevation_max_m"] == 1.5


# ------------------------------------------------------------------------------------- consistency


def test_a_failed_build_leaves_the_previous_site_untouched(site, monkeypatch, capsys):
    """The issue's case: a second build that fails must not leave new heights beside the old site.json."""
    before = snapshot(site)
    rc, out, err = cli(["site", "build", "--size", "20", "--seed", "1", "--friction", "nan", "--out", site], capsys)
    assert_clean_error(rc, err, "--friction")
    import quadinspect.report.terrain as figures

    def broken(site_, path):
        Path(path).write_bytes(b"half a png")
        raise RuntimeError("disk trouble while drawing")

    monkeypatch.setattr(figures, "site_figure", broken)
    rc, out, err = cli(["site", "build", "--size", "20", "--seed", "1", "--out", site], capsys)
    assert rc == 1 and "Traceback" not in err and "\n" not in err.strip()
    assert snapshot(site) == before
    assert leftovers(site.parent) == []
    rc, out, err = cli(["plan", "--site", site, "--out", site.parent / "R"], capsys)
    assert rc == 0, err


@pytest.mark.parametrize(
    ("at", "nth"),
    [("fsync", 1), ("fsync", 2), ("fsync", 3), ("replace", 1), ("replace", 2), ("replace", 3), ("rename", 1)],
)
def test_sigkill_mid_write_leaves_the_previous_site(site, at, nth):
    before = snapshot(site)
    res = run_killed(["site", "build", "--size", "20", "--seed", "1", "--out", site], at=at, nth=nth)
    assert res.returncode == -signal.SIGKILL, res.stderr
    assert snapshot(site) == before
    s = load_site(site)  # the next command reads the folder: the old site, whole
    assert s.seed == 0


def test_sigint_mid_write_is_a_clean_stop(site):
    before = snapshot(site)
    res = run_killed(["site", "build", "--size", "20", "--seed", "1", "--out", site], at="fsync", nth=2, sig="SIGINT")
    assert res.returncode == 130, res.stderr
    assert "Traceback" not in res.stderr and res.stderr.strip().startswith("interrupted")
    assert snapshot(site) == before
    assert leftovers(site.parent) == []


def test_killed_from_outside_while_writing(site):
    """A real kill (no hook): wait until the build is writing its staging folder, then SIGKILL it."""
    before = snapshot(site)
    proc = subprocess.Popen(
        [sys.executable, "-c", "import sys; from quadinspect.cli import main; sys.exit(main(sys.argv[1:]))",
         "site", "build", "--size", "30", "--seed", "2", "--out", str(site)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not list(site.parent.glob(".S.*.staging")) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        proc.kill()
    finally:
        proc.wait(timeout=60)
    assert snapshot(site) == before or load_site(site).seed == 2  # old site, or the new one whole
    load_site(site)


def test_without_renameat2_a_kill_between_the_renames_is_an_error_not_a_mix(site, monkeypatch, capsys):
    import os

    import quadinspect.fileio as fio

    monkeypatch.setattr(fio, "_exchange", lambda a, b: False)
    real = os.rename
    calls = []

    def rename(a, b):
        calls.append((a, b))
        if len(calls) == 3:  # 1: try stage → out (not empty), 2: out → .old, 3: stage → out
            raise KeyboardInterrupt
        return real(a, b)

    monkeypatch.setattr(fio.os, "rename", rename)
    rc, out, err = cli(["site", "build", "--size", "20", "--seed", "1", "--out", site], capsys)
    assert rc == 130
    monkeypatch.setattr(fio.os, "rename", real)
    rc, out, err = cli(["plan", "--site", site, "--out", site.parent / "R"], capsys)
    assert_clean_error(rc, err, "site file not found")


# ------------------------------------------------------------------------------------------ plan


@pytest.mark.parametrize(
    ("doc", "args", "needles"),
    [
        ({"bounds_m": [0, 0, 1e12, 1e12]}, [], ["cap", "--cell"]),
        ({"bounds_m": [0, 0, 120, 120]}, ["--cell", "0.001"], ["cap", "--cell ≥"]),
        ({"bounds_m": [0, 0, 120, 120]}, ["--cell", "0"], ["--cell"]),
        ({"bounds_m": [0, 0, 120, 120]}, ["--margin", "60"], ["--margin"]),
        ({"bounds_m": [0, 0, 120, 120]}, ["--speed", "0"], ["--speed"]),
        ({"bounds_m": [0, 0, 120]}, [], ["bounds_m"]),
        ({"bounds_m": [0, 0, "a", 1]}, [], ["bounds_m"]),
        ({"bounds_m": [0, 0, 0, 0]}, [], ["extent"]),
        ({"size_m": "big"}, [], ["size_m"]),
        ({"other": 1}, [], ["bounds_m"]),
        ([1, 2, 3], [], ["JSON object"]),
    ],
)
def test_plan_refuses_bad_sites_and_arguments(doc, args, needles, tmp_path, capsys):
    (tmp_path / "site.json").write_text(json.dumps(doc))
    rc, out, err = cli(["plan", "--site", tmp_path, "--out", tmp_path / "R", *args], capsys)
    assert_clean_error(rc, err, *needles)
    assert not (tmp_path / "R").exists()


@pytest.mark.parametrize("text", ["{", "", '{"bounds_m": [0, 0, NaN, 10]}', '{"bounds_m": [0, 0, Infinity, 10]}'])
def test_plan_refuses_malformed_site_json(text, tmp_path, capsys):
    (tmp_path / "site.json").write_text(text)
    rc, out, err = cli(["plan", "--site", tmp_path, "--out", tmp_path / "R"], capsys)
    assert_clean_error(rc, err, "site.json")


def test_plan_on_a_missing_site(tmp_path, capsys):
    rc, out, err = cli(["plan", "--site", tmp_path / "nowhere", "--out", tmp_path / "R"], capsys)
    assert_clean_error(rc, err, "site build")


def test_plan_killed_mid_write_keeps_the_previous_route(site, tmp_path, capsys):
    route = tmp_path / "R"
    rc, out, err = cli(["plan", "--site", site, "--out", route], capsys)
    assert rc == 0, err
    before = snapshot(route)
    res = run_killed(["plan", "--site", site, "--out", route, "--cell", "2"], at="fsync", nth=2)
    assert res.returncode == -signal.SIGKILL
    assert snapshot(route) == before


@pytest.mark.parametrize("name", ["heightmap.npy", "site.png"])
def test_plan_and_inspect_given_a_site_file_that_is_not_site_json(site, name, tmp_path, capsys):
    for argv in (["plan", "--site", site / name, "--out", tmp_path / "R"],
                 ["inspect", "--site", site / name, "--out", tmp_path / "I"]):  # fmt: skip
        rc, out, err = cli(argv, capsys)
        assert_clean_error(rc, err, "--site", name, "site directory")


def test_sigterm_mid_write_is_a_clean_stop(site):
    before = snapshot(site)
    res = run_killed(["site", "build", "--size", "20", "--seed", "1", "--out", site], at="fsync", nth=1, sig="SIGTERM")
    assert res.returncode == 143, res.stderr
    assert res.stderr.strip().startswith("terminated") and "Traceback" not in res.stderr
    assert snapshot(site) == before and leftovers(site.parent) == []


@pytest.mark.parametrize("errno_name", ["ENOSPC", "EIO", "EDQUOT"])
def test_a_full_disk_mid_write_is_a_clean_error(site, errno_name, monkeypatch, capsys):
    import errno
    import os

    import quadinspect.fileio as fio

    code = getattr(errno, errno_name)

    def full(fd):
        raise OSError(code, os.strerror(code))

    before = snapshot(site)
    monkeypatch.setattr(fio.os, "fsync", full)
    rc, out, err = cli(["site", "build", "--size", "20", "--seed", "1", "--out", site], capsys)
    assert_clean_error(rc, err, os.strerror(code))
    assert snapshot(site) == before and leftovers(site.parent) == []


def test_out_below_a_file_names_the_flag(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    for argv in (["site", "build", "--size", "20"], ["scenario", "show", "holes"]):
        rc, out, err = cli([*argv, "--out", tmp_path / "afile" / "sub"], capsys)
        assert_clean_error(rc, err, "afile")


def test_heights_mixed_in_from_another_site_are_refused_by_every_reader(site, tmp_path, capsys):
    """The issue's mix, made by hand (the writers can no longer make it): new heights beside old JSON."""
    other = tmp_path / "other"
    rc, out, err = cli(["site", "build", "--size", "20", "--seed", "1", "--out", other], capsys)
    assert rc == 0, err
    (site / "heightmap.npy").write_bytes((other / "heightmap.npy").read_bytes())
    with pytest.raises(Exception, match="sha256"):
        load_site(site)
    plan = ["plan", "--site", site, "--out", tmp_path / "R"]
    for argv in (plan, ["inspect", "--site", site, "--out", tmp_path / "I"]):
        rc, out, err = cli(argv, capsys)
        assert_clean_error(rc, err, "heightmap.npy", "sha256")


def test_site_json_records_the_heights_it_describes(site):
    from quadinspect.fileio import file_sha256

    meta = json.loads((site / "site.json").read_text())
    assert meta["heightmap_sha256"] == file_sha256(site / "heightmap.npy")
