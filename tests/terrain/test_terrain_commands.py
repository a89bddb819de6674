import json

import numpy as np
import pytest

from quadinspect.cli import main
from quadinspect.terrain.heightmap_import import save_png16


@pytest.mark.parametrize("kind", ["holes", "hurdles", "rough", "cubes"])
def test_scenario_show_writes_json_and_figure(tmp_path, capsys, kind):
    assert main(["scenario", "show", kind, "--seed", "3", "--out", str(tmp_path)]) == 0
    rec = json.loads((tmp_path / "scenario.json").read_text(), parse_constant=pytest.fail)  # strict JSON
    assert rec["kind"] == kind and rec["seed"] == 3
    assert 15 <= rec["distance"] <= 20 and rec["passability"]["ok"]
    for key in ("params", "start", "target", "obstacles"):
        assert key in rec
    assert (tmp_path / "scenario.png").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert kind in out and "passability: ok" in out


def test_scenario_show_rejects_an_unknown_kind(tmp_path):
    assert main(["scenario", "show", "stairs", "--out", str(tmp_path)]) == 2
    assert not (tmp_path / "scenario.json").exists()


def test_site_build_small_writes_the_three_files(tmp_path, capsys):
    assert main(["site", "build", "--size", "30", "--seed", "1", "--out", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "site.json").read_text())
    h = np.load(tmp_path / "heightmap.npy")
    assert h.shape == (301, 301) and h.dtype == np.float32
    assert meta["size_m"] == 30.0 and meta["bounds_m"] == [0.0, 0.0, 30.0, 30.0] and meta["seed"] == 1
    assert meta["elevation_min_m"] == pytest.approx(float(h.min()), abs=1e-4)
    assert (tmp_path / "site.png").stat().st_size > 20_000
    out = capsys.readouterr().out
    assert "30 m x 30 m" in out and "guardrail 4" in out


def test_site_build_from_a_16bit_png(tmp_path, capsys):
    h = np.add.outer(np.linspace(0, 1, 50), np.linspace(0, 2, 80))
    save_png16(tmp_path / "map.png", h, (0.0, 3.0))
    out = tmp_path / "site"
    argv = ["site", "build", "--heightmap", str(tmp_path / "map.png"), "--resolution", "0.5", "--elevation-range",
            "0", "3", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    meta = json.loads((out / "site.json").read_text())
    assert meta["bounds_m"] == [0.0, 0.0, 39.5, 24.5] and meta["size_m"] == [39.5, 24.5]
    assert meta["elevation_max_m"] == pytest.approx(3.0, abs=1e-4)
    assert meta["components"][0]["type"] == "user_terrain"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--size", "0"], "--size must be > 0"),
        (["--heightmap", "nope.npy"], "not found"),
        (["--size", "30", "--elevation-range", "0", "1"], "applies to --heightmap"),
    ],
)
def test_site_build_bad_arguments_exit_2(tmp_path, capsys, argv, message):
    assert main(["site", "build", *argv, "--out", str(tmp_path / "o")]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_site_build_full_size(tmp_path):
    assert main(["site", "build", "--out", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "site.json").read_text())
    assert meta["area_m2"] == 14400.0
    assert meta["elevation_min_m"] == -1.93 and meta["elevation_max_m"] == 5.33
