"""The robustness study's shipped files (scenarios/robustness_*.toml): every sweep file is a
campaign on a base scenario that exists, the lattice scenario is a base of its sweeps, and a
study cut to a short horizon runs through ``bearingrs sweep`` and the figure script."""

from __future__ import annotations

import importlib.util
import pathlib
import sys

import pytest

import bearingrs as br
from bearingrs.campaign import Campaign
from bearingrs.cli import main as bearingrs_main

from conftest import require

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python < 3.11
    import tomli as tomllib

ROOT = pathlib.Path(__file__).resolve().parent.parent
FILES = sorted((ROOT / "scenarios").glob("robustness_*.toml"))
SWEEPS = [p for p in FILES if "sweep" in tomllib.loads(p.read_text())]
SCENARIOS = [p for p in FILES if p not in SWEEPS]


def _bases(path: pathlib.Path) -> list[pathlib.Path]:
    base = tomllib.loads(path.read_text())["sweep"]["base"]
    return [path.parent / b for b in ([base] if isinstance(base, str) else base)]


def test_the_study_is_shipped():
    names = {p.stem.removeprefix("robustness_") for p in SWEEPS}
    wanted = {"period", "delay", "loss", "position_noise", "velocity_noise"}
    wanted |= {"gain_delay", "gain_period", "lattice_delay", "lattice_period"}
    assert wanted <= names, wanted - names
    assert [p.name for p in SCENARIOS] == ["robustness_lattice.toml"]


@pytest.mark.parametrize("path", SWEEPS, ids=[p.stem for p in SWEEPS])
def test_each_sweep_file_is_a_campaign_on_an_existing_base(path):
    campaign = Campaign.from_file(path)  # also builds the scenario of every grid value
    assert len(campaign) > 0
    for base in _bases(path):
        assert base.exists(), base
        scenario, _ = br.scenario_file.load(base)
        assert scenario.check().passed, f"{base.name}: an assumption fails"
    # every swept or fixed field is a communication or controller field the study names
    spec = campaign.spec()
    fields = set(spec["grid"]) | set(spec["fixed"])
    assert fields and all(f.split(".")[0] in ("communication", "controller") for f in fields)
    assert spec["tolerance"] == 0.5


def test_the_lattice_scenario_is_the_base_of_its_sweeps():
    (lattice,) = SCENARIOS
    users = [p for p in SWEEPS if lattice in _bases(p)]
    assert sorted(p.stem for p in users) == [
        "robustness_lattice_delay",
        "robustness_lattice_period",
    ]
    scenario, settings = br.scenario_file.load(lattice)
    assert scenario.formation.n == 36 and scenario.formation.n_followers == 32
    # the comment says how the file was made: that call gives the same scenario
    made = br.formations.lattice_scenario(
        6, 6, model="consistent_planar", seed=1, spacing=10.0, position_spread=1.0, leader_spacing=4
    )
    file = br.scenario_file
    assert file.dumps(file.to_document(made, settings)) == file.dumps(file.to_document(scenario))
    assert "br.formations.lattice_scenario(6, 6," in lattice.read_text()
    assert settings.t_final == 20.0


def _figures_module():
    path = ROOT / "docs" / "robustness_figures.py"
    spec = importlib.util.spec_from_file_location("robustness_figures", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_delay_study_runs_at_a_short_horizon(tmp_path):
    require("pandas", 'the sweep extra: pip install ".[sweep]"')
    doc = tomllib.loads((ROOT / "scenarios" / "robustness_delay.toml").read_text())
    (base,) = _bases(ROOT / "scenarios" / "robustness_delay.toml")
    # the shipped file, with its base found from elsewhere, a 1 s horizon and four delays
    text = (
        f'[sweep]\nbase = "{base.as_posix()}"\ntolerance = {doc["sweep"]["tolerance"]}\n'
        f"metrics = {doc['sweep']['metrics']!r}\nt_final = 1.0\n\n"
        '[grid]\n"communication.delay" = [0.0, 0.005, 0.01, 0.05]\n'
    ).replace("'", '"')
    sweep = tmp_path / "robustness_delay.toml"
    sweep.write_text(text)
    study = tmp_path / "study"
    code = bearingrs_main(["sweep", str(sweep), "--out", str(study / "delay"), "--quiet"])
    assert code == 0
    rows = br.campaign.load_runs(study / "delay")
    assert list(rows["status"]) == ["ok"] * 4
    # the lag error grows with the delay, from the ideal run's
    assert rows["final_position_error"].is_monotonic_increasing
    figures = _figures_module()
    assert figures.main([str(study), "--figures", str(tmp_path / "figures")]) == 0
    assert (tmp_path / "figures" / "robustness_delay.png").stat().st_size > 10_000
    assert "| 0.05 | 1 of 1 |" in (study / "tables.md").read_text()
