"""A resumed run warns about every setting its command line changed against the run's saved config."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from quadinspect.rl.runlog import config_changes, write_run_config


@dataclass
class _Inner:
    lr: float = 3e-4
    clips: tuple[str, ...] = ("a", "b")


@dataclass
class _Cfg:
    out: str = "runs/x"
    iterations: int = 100
    inner: _Inner = field(default_factory=_Inner)


def test_config_changes_names_each_changed_nested_field_and_nothing_else(tmp_path: Path):
    write_run_config(tmp_path, _Cfg(), resume=False)
    assert config_changes(tmp_path / "config.yaml", _Cfg()) == []  # tuples survive the YAML round trip
    got = config_changes(tmp_path / "config.yaml", _Cfg(out="runs/y", iterations=300, inner=_Inner(lr=1e-4)))
    assert got == ["inner.lr: 0.0003 → 0.0001"]  # more iterations and a new run folder are how runs go on
    assert config_changes(tmp_path / "missing.yaml", _Cfg()) == []


def test_resume_warns_with_the_changes_and_a_fresh_start_does_not(tmp_path: Path):
    write_run_config(tmp_path, _Cfg(inner=_Inner(clips=("a",))), resume=False)
    with pytest.warns(UserWarning, match=r"inner\.clips: \['a'\] → \['a', 'b'\]"):
        write_run_config(tmp_path, _Cfg(), resume=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_run_config(tmp_path, _Cfg(iterations=5), resume=False)  # a fresh run replaces the config
        write_run_config(tmp_path, _Cfg(iterations=9), resume=True)  # only extended: silent
