"""A sweep's plan and size: the fast planner gives exactly the plan of its definition (one
``RunConfig.with_overrides`` per grid point), a spec's size and cost come before any planning,
and a spec of too many runs is refused unless --max-runs is raised."""

from __future__ import annotations

import pytest

from cli.main import main as cli
from experiments import sweep
from experiments.evaluation import CALIBRATION_SPEED_MM_S
from experiments.sweep import plan as planning
from experiments.sweep.spec import read_spec
from rover_sim.config import RunConfig
from rover_sim.paths import WINDING_LENGTH_M

SPECS = {
    "top level": '[grid]\npath = ["straight", "winding"]\nspeed_mm_s = [100, 500]\n'
                 'controller = ["pid", "ccc"]\nfriction_angle_deg = [28, 33]\nseed = [1, 2]\n',
    "every section": '[grid]\nsoil.bekker_n = [0.9, 1.1]\n'
                     'extra_friction_nm = [{lb = 1.5}, {rf = 0.2, lf = 1}]\n'
                     'gyro.arw_deg_per_sqrt_h = [0.1, 0.2]\ndriver.lookahead_max_m = [0.4, 0.5]\n'
                     'track_seed = [3, 4]\nrobot_seed = [1]\n'
                     '[fixed]\ntimestep_s = 0.002\ngearbox_friction_nm = 0.3\n'
                     'soil.preset = "lete-sand"\ncell_m = 0.04\n'
                     '[calibration]\nspeed_mm_s = 300\nrobot_seed = 2\n',
    "fixed only": '[fixed]\npath = "winding"\ncontroller = "ccc"\n',
    # a section's check across sections (this wheel on that robot) sees the point's own robot
    "robots": '[grid]\nrobot = ["rocker-bogie"]\nextra_friction_nm = [{lb = 1.0}, {lm = 1.0}]\n'
              "seed = [1, 2]\n",
}


@pytest.mark.parametrize("name", list(SPECS))
def test_the_plan_is_its_definition(name):
    spec = read_spec(SPECS[name])
    plan, definition = sweep.make_plan(spec), planning.plan_by_definition(spec)

    def rows(p):
        return [(r.id, r.params, r.config, r.needs, r.role) for r in p.runs]

    assert rows(plan) == rows(definition)
    assert [list(r.config) for r in plan.runs] == [list(r.config) for r in definition.runs]
    assert plan.calibrations == definition.calibrations
    assert all(r.id == sweep.config_hash(r.config) for r in plan.runs)
    assert all(plan.calibration_config(r.needs[0]) for r in plan.runs)


@pytest.mark.parametrize("text", [
    "[grid]\nseed = [1, 2]\nbekker_n = [1.0, 3.0]\nspeed_mm_s = [100, 4000]\n",
    "[grid]\nspeed_mm_s = [100, 4000]\nseed = [1, 2]\nbekker_n = [1.0, 3.0]\n",
    "[grid]\nextra_friction_nm = [{lb = 1.5}, {xx = 1}]\n",
    '[grid]\nspeed_mm_s = ["fast"]\n',
    '[grid]\ncontroller = ["pid", "pdi"]\n',
    "[grid]\ntrack_seed = [-1]\n",
    "[fixed]\nsample_rate_hz = 33\n",
    "[grid]\ntimestep_s = [0.001, 0.003]\n",
    "[grid]\nseed = [1]\n[calibration]\nspeed_mm_s = 5000\n",
    '[grid]\nrobot = ["rocker-bogie", "pioneer-at"]\n'
    'extra_friction_nm = [{lb = 1.0}, {lm = 1.0}]\n',
])
def test_an_impossible_point_gets_the_definitions_message(text):
    """The first impossible point in grid order, with with_overrides' own message."""
    spec = read_spec(text)
    with pytest.raises(ValueError) as expected:
        for params in spec.points():
            RunConfig().with_overrides(params)
        planning.plan_by_definition(spec)
    with pytest.raises(ValueError) as got:
        sweep.make_plan(spec)
    assert str(got.value).startswith("spec: ")
    assert str(expected.value) in str(got.value)


def test_a_section_is_built_once_per_combination_of_its_values(monkeypatch):
    """What keeps planning cheap: 5 x 3 x 2 points, 3 soil sections, 2 gyro sections, and one
    RunConfig per point from them."""
    spec = read_spec("[grid]\nseed = [1, 2, 3, 4, 5]\nbekker_n = [0.8, 0.9, 1.0]\n"
                     "gyro.arw_deg_per_sqrt_h = [0.1, 0.2]\n")
    sections, configs = [], []
    build_section, from_dict = planning.section_from_dict, RunConfig.from_dict.__func__
    monkeypatch.setattr(planning, "section_from_dict",
                        lambda name, data: sections.append(name) or build_section(name, data))
    monkeypatch.setattr(RunConfig, "from_dict", classmethod(
        lambda cls, data: configs.append(not isinstance(data.get("soil"), dict))
        or from_dict(cls, data)))
    sweep.make_plan(spec)
    assert sorted(sections) == ["body", "drive_train", "driver", "encoder", "gyro", "gyro",
                                "p2os", "soil", "soil", "soil", "track"]
    assert configs.count(True) == 30  # built from the shared sections (the rest: calibrations)


def test_a_planned_config_is_a_fresh_copy():
    plan = sweep.make_plan(read_spec("[grid]\nseed = [1, 2]\n[fixed]\nextra_friction_nm = "
                                     "{lb = 1.5}\n"))
    config = plan.runs[0].config
    config["soil"]["bekker_n"] = 99.0
    config["drive_train"]["extra_friction_nm"]["lb"] = 7.0
    for run in plan.runs:
        assert run.config["soil"]["bekker_n"] is None
        assert run.config["drive_train"]["extra_friction_nm"] == {"lb": 1.5}


def seconds(length_m: float, speed_mm_s: float) -> float:
    return planning.WALL_PER_SIMULATED_S * (length_m / (speed_mm_s / 1000)
                                            + planning.EXTRA_SIMULATED_S)


def test_the_estimate_comes_from_the_lists_alone():
    spec = read_spec('[grid]\npath = ["straight", "winding"]\nspeed_mm_s = [100, 500]\n'
                     "seed = [1, 2, 3]\nfriction_angle_deg = [28, 33]\n")
    est = sweep.estimate(spec)
    assert (est.runs, est.settings) == (24, 2) == (spec.n_runs, 2)
    per_run = (seconds(10, 100) + seconds(10, 500) + seconds(WINDING_LENGTH_M, 100)
               + seconds(WINDING_LENGTH_M, 500)) / 4
    calibrations = seconds(WINDING_LENGTH_M, CALIBRATION_SPEED_MM_S) + seconds(
        10, CALIBRATION_SPEED_MM_S)
    assert est.core_seconds == pytest.approx(24 * per_run + 2 * calibrations, rel=1e-12)
    fixed = sweep.estimate(read_spec('[fixed]\npath = "winding"\nspeed_mm_s = 400\n'
                                     "[calibration]\nspeed_mm_s = 1000\n"))
    assert (fixed.runs, fixed.settings) == (1, 1)
    assert fixed.core_seconds == pytest.approx(
        seconds(WINDING_LENGTH_M, 400) + seconds(WINDING_LENGTH_M, 1000) + seconds(10, 1000))


def test_a_million_runs_are_counted_without_building_one(monkeypatch):
    spec = read_spec(f"[grid]\nseed = {list(range(1000))}\ntrack_seed = {list(range(1000))}\n")
    monkeypatch.setattr(RunConfig, "from_dict", None)  # any RunConfig built would fail
    assert spec.n_runs == sweep.estimate(spec).runs == 10**6


def write(tmp_path, text):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def test_too_many_runs_are_refused_in_one_line_before_anything(tmp_path, capsys):
    spec = write(tmp_path, f"[grid]\nseed = {list(range(1000))}\n"
                           f"track_seed = {list(range(1000))}\n")
    out = tmp_path / "out"
    assert cli(["sweep", str(spec), "--out", str(out), "--jobs", "2"]) == 2
    err = capsys.readouterr().err
    assert err == (f"rover-sim sweep: error: {spec}: 1000000 runs in 1 physical setting (+2 "
                   "calibration runs), about 5.1 days of computing on one core, 2.5 days on 2 "
                   "workers: more than --max-runs 10000; raise --max-runs to run them all\n")
    assert not out.exists()


def test_max_runs_raises_the_limit(tmp_path, capsys):
    spec = write(tmp_path, "[grid]\nseed = [1, 2, 3]\n")
    out = tmp_path / "out"
    assert cli(["sweep", str(spec), "--out", str(out), "--max-runs", "2"]) == 2
    assert "3 runs in 1 physical setting" in capsys.readouterr().err
    out.mkdir()
    (out / "mine.txt").write_text("keep")  # refused past the limit, before any run
    assert cli(["sweep", str(spec), "--out", str(out), "--max-runs", "3"]) == 2
    assert "holds no sweep" in capsys.readouterr().err
    assert cli(["sweep", str(spec), "--out", str(out), "--max-runs", "0"]) == 2
    assert "--max-runs must be an integer >= 1" in capsys.readouterr().err


def test_a_big_spec_says_its_size_before_planning(tmp_path, capsys, monkeypatch):
    from cli import sweep as command

    monkeypatch.setattr(command, "NOTICE_RUNS", 2)

    def make_plan(spec, *, where):
        print("planning", file=__import__("sys").stderr)
        raise ValueError("stop here")

    monkeypatch.setattr(sweep, "make_plan", make_plan)
    spec = write(tmp_path, "[grid]\nseed = [1, 2, 3]\n")
    assert cli(["sweep", str(spec), "--out", str(tmp_path / "out"), "--jobs", "1"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith(f"sweep: {spec}: 3 runs in 1 physical setting (+2 calibration "
                               "runs), about ")
    assert lines[0].endswith("planning them (~0 s)")
    assert lines[1:] == ["planning", "rover-sim sweep: error: stop here"]


@pytest.mark.parametrize("seconds_, text", [(40, "40 s"), (130, "2.2 min"), (1200, "20 min"),
                                            (3 * 3600, "3 h"), (1.6e6, "19 days")])
def test_rough_durations(seconds_, text):
    from cli.sweep import rough_duration

    assert rough_duration(seconds_) == text
