"""`scripts/ship_skill.py`: the training lineage it reports follows the warm starts through the
committed checkpoints, and it refuses what it cannot ship."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

from quadinspect.errors import QuadinspectError

REPO = Path(__file__).resolve().parents[1]
CUBES = REPO / "checkpoints/skill/cubes_rays/prior/prior.pt"


def _script():
    spec = importlib.util.spec_from_file_location("ship_skill", REPO / "scripts/ship_skill.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["ship_skill"] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.skipif(not CUBES.is_file(), reason="committed cubes prior missing")
def test_lineage_follows_the_warm_starts_into_checkpoints() -> None:
    links = _script().lineage(CUBES)
    assert [x["checkpoint"] for x in links] == [
        f"checkpoints/skill/{run}/prior/prior.pt" for run in ("cubes_rays", "cubes_v4", "flat_v4", "flat_v3", "flat_v2")
    ]
    assert [x["iterations"] for x in links] == [700, 550, 150, 150, 400]
    assert [x["scenario"] for x in links] == ["cubes", "cubes", "flat", "flat", "flat"]
    assert all(x["wall_s"] > 0 for x in links)


@pytest.mark.skipif(not CUBES.is_file(), reason="committed cubes prior missing")
def test_lineage_finds_a_warm_start_recorded_as_another_clones_absolute_path(tmp_path) -> None:
    """Runs record the absolute path they were started from; in another clone the lineage must follow
    the same file under this repository's checkpoints/, not stop or report the foreign path."""
    recorded = "/elsewhere/clone/checkpoints/skill/flat_v2/prior/prior.pt"
    head = tmp_path / "prior.pt"
    torch.save({"config": {"task": {"scenario": "flat"}, "prior": {"init_checkpoint": recorded}}, "iter": 7}, head)
    links = _script().lineage(head)
    assert [x["checkpoint"] for x in links[1:]] == ["checkpoints/skill/flat_v2/prior/prior.pt"]
    assert links[0]["iterations"] == 7 and links[1]["iterations"] == 400


def test_refuses_a_checkpoint_of_another_scenario_or_without_weights(tmp_path) -> None:
    ship = _script()
    with pytest.raises(QuadinspectError, match="trained on 'cubes', not 'holes'"):
        ship.ship("holes", ship.ShipConfig(checkpoint=CUBES))
    bare = tmp_path / "bare.pt"
    torch.save({"config": {"task": {"scenario": "flat"}}, "obs_layout": {}}, bare)
    with pytest.raises(QuadinspectError, match="not a skill checkpoint"):
        ship.ship("flat", ship.ShipConfig(checkpoint=bare))


HOLES_300 = REPO / "checkpoints/skill/holes_v5/prior/checkpoints/model_300.pt"


@pytest.mark.skipif(not HOLES_300.is_file(), reason="committed holes checkpoints missing")
def test_a_checkpoint_taken_mid_run_counts_the_wall_time_up_to_its_iteration() -> None:
    ship = _script()
    mid = ship.lineage(HOLES_300)[0]
    end = ship.lineage(HOLES_300.parents[1] / "prior.pt")[0]
    assert (mid["iterations"], end["iterations"]) == (300, 600)
    assert 0 < mid["wall_s"] < 0.7 * end["wall_s"]
