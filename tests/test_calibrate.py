"""`rover-sim calibrate`: the space refused in one line, the objective's exact values, a smoke
study end to end, its resume after a real SIGKILL, and `--set-file` (best.json) on the other
commands."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, rover_sim
from experiments.calibrate import objective
from experiments.calibrate.space import SpaceError, parse_space

#: A small space for the smoke studies: two parameters and a fixed step of 2.5 ms, not the
#: default 5 ms, so that the [fixed] table's effect shows in best.json and the runs' configs.
SMOKE_SPACE = """
[fixed]
timestep_s = 0.0025

[params.controller_bandwidth_rad_s]
low = 4.0
high = 10.0
scale = "log"
source = "test"

[params.sand_depth_m]
low = 0.015
high = 0.03
source = "test"
"""


def _param(key: str, low, high, extra: str = "") -> str:
    return f'[params.{key}]\nlow = {low}\nhigh = {high}\nsource = "s"\n{extra}\n'


# --- the space ------------------------------------------------------------------------------

@pytest.mark.parametrize(("text", "words"), [
    (_param("bogus_knob", 1, 2), "unknown parameter 'bogus_knob'"),
    (_param("controller_bandwidth_rad_s", 1.0, 12.0),
     "low 1: controller_bandwidth_rad_s must be a finite number in [2, 12]"),
    (_param("chassis_mass_kg", 12.0, 40.0), "high 40: chassis_mass_kg must be"),
    (_param("speed_mm_s", 100, 500), "the experiments set the path, speed"),
    (_param("sand_depth_m", 0.0, 0.03, 'scale = "log"'), "a log scale needs low > 0"),
    (_param("sand_depth_m", 0.03, 0.02), "low (0.03) must be below high (0.02)"),
    (_param("sand_depth_m", 0.01, 0.02, 'scale = "cubic"'), "scale must be linear or log"),
    (_param("sand_depth_m", 0.01, 0.02, "step = 1"), "unknown key 'step'"),
    ('[params.sand_depth_m]\nlow = 0.01\nhigh = 0.02\n', "source must say where"),
    (_param("soil.preset", 0, 1), "soil.preset is not a number"),
    ("[grid]\nx = 1\n", "unknown table 'grid'"),
    ("[fixed]\ntimestep_s = 0.0025\n", "no parameters"),
    (_param("friction", 0.5, 0.7) + _param("friction_angle_deg", 28, 33),
     "set the same parameter"),
    ("[fixed]\nsand_depth_m = 0.02\n" + _param("sand_depth_m", 0.01, 0.03),
     "[fixed] and [params.sand_depth_m] set the same parameter"),
    # it said "give it as reproduce's robots argument", which calibrate has none of
    ('[fixed]\nrobot = "husky-class"\n' + _param("sand_depth_m", 0.01, 0.03),
     "[fixed]: robot cannot be set (a study calibrates the Pioneer AT, the paper's robot, on "
     "skid steering)"),
    ('[fixed]\nsteering = "ackermann"\n' + _param("sand_depth_m", 0.01, 0.03),
     "[fixed]: steering cannot be set (a study calibrates the Pioneer AT"),
])
def test_a_bad_space_is_refused_naming_the_key(text, words):
    with pytest.raises(SpaceError) as info:
        parse_space(text, where="s.toml")
    message = str(info.value)
    assert message.startswith("s.toml: ") and words in message and "\n" not in message


def test_the_shipped_space_parses_with_a_source_for_every_range():
    from experiments.calibrate.space import read_space

    space, _ = read_space(ROOT / "experiments" / "specs" / "pioneer_calibration.toml")
    assert len(space.params) >= 10 and space.fixed == {}  # the run's converged step, 5 ms
    assert all(len(p.source) > 20 for p in space.params)
    assert {"controller_bandwidth_rad_s", "current_limit_nm", "chassis_com_x_m",
            "friction_angle_deg", "sand_depth_m"} <= set(space.keys)


def test_the_knobs_space_adds_the_new_knobs_to_the_shipped_space():
    from experiments.calibrate.space import read_space

    space, _ = read_space(ROOT / "experiments" / "specs" / "pioneer_calibration_knobs.toml")
    shipped, _ = read_space(ROOT / "experiments" / "specs" / "pioneer_calibration.toml")
    assert space.fixed == {}  # the default step and operator (the follower): see its header
    assert set(shipped.keys) < set(space.keys)
    assert set(space.keys) - set(shipped.keys) == {
        "stall_torque_spread", "floor_breakaway_ratio", "floor_stribeck_speed_m_s"}
    ranges = {p.key: (p.low, p.high) for p in space.params}
    assert ranges["floor_breakaway_ratio"] == (1.0, 1.5)
    assert ranges["stall_torque_spread"] == (0.0, 0.1)
    assert all(len(p.source) > 20 for p in space.params)


@pytest.mark.parametrize(("args", "words"), [
    (["--seeds", "1,4"], "--seeds: distinct calibration seeds 0-3, got 1,4 (seeds 4 and above"),
    (["--trials", "0"], "--trials must be an integer >= 1"),
    (["--bad-space"], "unknown parameter 'bogus'"),
])
def test_the_command_refuses_in_one_line_and_writes_nothing(tmp_path, args, words):
    space = tmp_path / "space.toml"
    bad = "--bad-space" in args
    space.write_text(_param("bogus", 1, 2) if bad else SMOKE_SPACE)
    out = tmp_path / "study"
    result = rover_sim("calibrate", space, "--out", out, "--smoke",
                       *[a for a in args if a != "--bad-space"])
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and words in result.stderr, result.stderr
    assert not out.exists()


# --- the objective --------------------------------------------------------------------------

PAPER_T1 = [  # two straight runs and two winding runs of a made-up paper
    {"path": "straight", **{f"{r}_{c}_mm": v for r in objective.TABLE1_RULES
                            for c, v in (("x", 100.0), ("y", 0.0))}},
    {"path": "straight", **{f"{r}_{c}_mm": v for r in objective.TABLE1_RULES
                            for c, v in (("x", -100.0), ("y", 0.0))}},
    {"path": "winding", **{f"{r}_{c}_mm": v for r in objective.TABLE1_RULES
                           for c, v in (("x", 0.0), ("y", 1000.0))}},
    {"path": "winding", **{f"{r}_{c}_mm": v for r in objective.TABLE1_RULES
                           for c, v in (("x", 0.0), ("y", 600.0))}},
]
PAPER_T2 = {"pid": {"baseline": 300.0}, "ccc": {"baseline": 200.0}}


def _row(path: str, x: float, y: float, **extra) -> dict:
    return {"path": path, **{r: {"x_mm": x, "y_mm": y} for r in ("baseline", "er1", "er2")},
            **extra}


def test_the_objective_terms_have_their_documented_values():
    seed_a = {"table1": [_row("straight", 50.0, 120.0), _row("winding", 0.0, 200.0)],
              "table2_runs": [_row("winding", 300.0, 400.0, controller="pid", speed_mm_s=200.0,
                                   s_left=0.2, s_right=0.2),
                              _row("winding", 0.0, 200.0, controller="ccc", speed_mm_s=200.0,
                                   s_left=0.3, s_right=0.1)]}
    seed_b = {"table1": [_row("straight", 50.0, 80.0), _row("winding", 0.0, 400.0)],
              "table2_runs": []}
    found = objective.terms([seed_a, seed_b], PAPER_T1, PAPER_T2)
    # straight X: paper mean 0, sd 141.42 (> 100 mm), rms 100; candidate mean 50, rms 50
    sd = math.sqrt(2) * 100
    assert found["t1_straight_baseline_x_mean"]["d"] == pytest.approx(50 / sd, rel=1e-12)
    assert found["t1_straight_er1_x_rms"]["d"] == pytest.approx(
        0.5 * math.log((50**2 + 50**2) / (100**2 + 50**2)), rel=1e-12)
    # straight Y: paper mean 0, sd 0 -> the 100 mm floor; candidate mean 100
    assert found["t1_straight_er2_y_mean"]["d"] == pytest.approx(1.0, rel=1e-12)
    # winding Y: paper mean 800, sd 282.8; candidate mean 300, rms sqrt((200^2+400^2)/2)
    assert found["t1_winding_baseline_y_mean"]["d"] == pytest.approx(-500 / (200 * math.sqrt(2)))
    cand_rms, paper_rms = math.sqrt(1e5), math.sqrt((1000**2 + 600**2) / 2)
    assert found["t1_winding_baseline_y_rms"]["sim"] == pytest.approx(cand_rms)
    assert found["t1_winding_baseline_y_rms"]["d"] == pytest.approx(
        0.5 * math.log((cand_rms**2 + 2500) / (paper_rms**2 + 2500)))
    # Table II: PID's one run is 500 mm off, CCC's 200 mm
    assert found["t2_pid_baseline"]["d"] == pytest.approx(0.5 * math.log(252500 / 92500))
    assert found["t2_ccc_baseline"]["d"] == pytest.approx(0.0, abs=1e-15)
    # Figure 7 at 200 mm/s: S equal (0.2 and 0.2): d = (ln 1 + 0.1) / 0.1 = 1
    assert found["fig7_200"]["d"] == pytest.approx(1.0)
    # over-counts: straight mean Y 100 mm = 1 % (not above 1 %): 0; winding 3 %: 0
    assert found["straight_over_count"]["d"] == pytest.approx(0.0, abs=1e-12)
    assert found["winding_over_count"]["d"] == pytest.approx(0.0, abs=1e-12)
    scores = objective.group_scores(found)
    t1 = [t["d"] ** 2 for t in found.values() if t["group"] == "table1"]
    assert len(t1) == 24 and scores["table1"] == pytest.approx(sum(t1) / 24)
    assert scores["table2"] == pytest.approx((0.5 * math.log(252500 / 92500)) ** 2 / 2)
    assert scores["fig7"] == pytest.approx(1.0) and scores["over_count"] == 0.0
    assert objective.value(found) == pytest.approx(sum(scores.values()))
    assert objective.objectives(found) == pytest.approx(
        (scores["table1"] + scores["over_count"], scores["table2"] + scores["fig7"]))


def test_the_over_count_and_figure7_terms_grow_past_their_limits():
    rows = [_row("straight", 0.0, 300.0), _row("winding", 0.0, 100.0)]
    runs = [_row("winding", 0, 0, controller=c, speed_mm_s=600.0, s_left=s, s_right=s)
            for c, s in (("pid", 0.1), ("ccc", 0.2))]
    found = objective.terms([{"table1": rows, "table2_runs": runs}], PAPER_T1, PAPER_T2)
    assert found["straight_over_count"]["d"] == pytest.approx(2.0)  # 3 % - 1 %, per 1 %
    assert found["winding_over_count"]["d"] == pytest.approx(2.0)  # 3 % - 1 %
    assert found["fig7_600"]["d"] == 3.0  # (ln 2 + 0.1) / 0.1 = 7.9, capped at 3
    runs[1]["s_left"] = runs[1]["s_right"] = 0.105
    found = objective.terms([{"table1": rows, "table2_runs": runs}], PAPER_T1, PAPER_T2)
    assert found["fig7_600"]["d"] == pytest.approx((math.log(1.05) + 0.1) / 0.1)


def test_a_term_without_runs_is_left_out_of_its_group():
    found = objective.terms([{"table1": [_row("straight", 0.0, 0.0)], "table2_runs": []}],
                            PAPER_T1, PAPER_T2)
    assert math.isnan(found["t1_winding_er1_y_mean"]["d"])
    assert math.isnan(found["t2_pid_baseline"]["d"])
    assert objective.group_scores(found)["table2"] == 0.0
    assert math.isfinite(objective.value(found))


def test_the_best_point_at_the_edge_of_its_range_is_flagged():
    from experiments.calibrate.report import edges

    space = parse_space(_param("controller_bandwidth_rad_s", 3.0, 12.0, 'scale = "log"')
                        + _param("sand_depth_m", 0.015, 0.035), where="s")
    assert edges(space, {"controller_bandwidth_rad_s": 3.2, "sand_depth_m": 0.025}) == {
        "controller_bandwidth_rad_s": "low"}  # log: 3.2 is 4.7 % of the way from 3 to 12
    assert edges(space, {"controller_bandwidth_rad_s": 6.0, "sand_depth_m": 0.034}) == {
        "sand_depth_m": "high"}
    assert edges(space, {"controller_bandwidth_rad_s": 3.4, "sand_depth_m": 0.025}) == {}


# --- the journal: orphans and torn lines ----------------------------------------------------

def test_a_trial_left_running_is_failed_and_requeued_once(tmp_path):
    from optuna.trial import TrialState

    from experiments.calibrate.study import counted, load_study, recover

    space = parse_space(SMOKE_SPACE, where="s")
    study = load_study(tmp_path, "tpe", 2, False)
    done = study.ask(space.distributions())
    study.tell(done, 1.0)
    cut = study.ask(space.distributions())  # its process "killed": left RUNNING
    params = dict(cut.params)
    study = load_study(tmp_path, "tpe", 2, False)  # the next process
    assert recover(study) == [cut.number]
    assert recover(load_study(tmp_path, "tpe", 2, False)) == []  # idempotent
    trials = load_study(tmp_path, "tpe", 2, False).get_trials()
    assert [t.state for t in trials] == [TrialState.COMPLETE, TrialState.FAIL,
                                         TrialState.WAITING]
    assert [counted(t) for t in trials[:2]] == [True, False]
    assert trials[2].system_attrs["fixed_params"] == params
    assert trials[2].user_attrs["retry_of"] == cut.number
    again = study.ask(space.distributions())
    assert again.number == 2 and again.params == params


def test_a_journal_line_cut_short_is_removed(tmp_path):
    from experiments.calibrate.study import repair_journal

    journal = tmp_path / "journal.log"
    journal.write_bytes(b'{"a":1}\n{"b":2}\n{"c":')
    (tmp_path / "journal.log.lock").symlink_to(tmp_path / "gone")
    repair_journal(journal)
    assert journal.read_bytes() == b'{"a":1}\n{"b":2}\n'
    assert not (tmp_path / "journal.log.lock").is_symlink()


# --- the study's machinery on made-up results (no physics) ---------------------------------

def _made_up(seeds, overrides, run_set, work, executor):
    """Results of a made-up robot whose errors grow away from 6 rad/s and a 2 cm layer."""
    err = 400 * abs(math.log(overrides["controller_bandwidth_rad_s"] / 6)) + \
        2e4 * abs(overrides["sand_depth_m"] - 0.02)
    out = []
    for seed in seeds:
        e = err * (1 + 0.1 * seed)
        t2 = [_row("winding", e, e, controller=c, speed_mm_s=200.0, s_left=s, s_right=s)
              for c, s in (("pid", 0.2), ("ccc", 0.1 + e / 1e4))]
        t1 = [_row(path, e, y, s_left=0.1, s_right=0.1)
              for path, y in (("straight", 50), ("winding", 900))]
        out.append({"seed": seed, "table1": t1, "table2_runs": t2})
    return out


@pytest.mark.parametrize("sampler", ["tpe", "cmaes", "nsga2"])
def test_every_sampler_runs_a_study_and_writes_its_outputs(tmp_path, monkeypatch, sampler):
    from experiments.calibrate import study as study_module

    monkeypatch.setattr(study_module, "simulate_seeds", _made_up)
    space = parse_space(SMOKE_SPACE, where="s")
    log = io.StringIO()
    study = study_module.run_study(space, SMOKE_SPACE, tmp_path / "s", None, trials=12,
                                   seeds=[1, 2, 3], sampler=sampler, run_set="smoke", log=log)
    rows = _trials(tmp_path / "s")
    assert len(rows) == 12 and log.getvalue().count("calibrate: trial ") == 12
    states = {r["state"] for r in rows}
    if sampler == "nsga2":  # two objectives: no pruning, every seed at once
        assert states == {"COMPLETE"} and (tmp_path / "s" / "pareto_front.png").exists()
        assert all(r["objective_1"] and r["objective_2"] for r in rows)
    else:
        assert states <= {"COMPLETE", "PRUNED"} and len(study.directions) == 1
    pruned = [r for r in rows if r["state"] == "PRUNED"]
    assert all(r["seeds"] in ("1", "1 2") for r in pruned)
    assert all(r["seeds"] == "1 2 3" for r in rows if r["state"] == "COMPLETE")
    best = json.loads((tmp_path / "s" / "best.json").read_text())
    complete = [r for r in rows if r["state"] == "COMPLETE"]
    assert float(min(complete, key=lambda r: float(r["value"]))["sand_depth_m"]) == \
        best["sand_depth_m"]
    assert "fANOVA importance" in (tmp_path / "s" / "report.md").read_text()


def test_tpe_prunes_a_poor_trial_after_its_first_seed(tmp_path, monkeypatch):
    from experiments.calibrate import study as study_module

    monkeypatch.setattr(study_module, "simulate_seeds", _made_up)
    space = parse_space(SMOKE_SPACE, where="s")
    study_module.run_study(space, SMOKE_SPACE, tmp_path / "s", None, trials=20,
                           seeds=[1, 2, 3], run_set="smoke", log=io.StringIO())
    rows = _trials(tmp_path / "s")
    assert any(r["state"] == "PRUNED" for r in rows), [r["value"] for r in rows]


# --- end to end -----------------------------------------------------------------------------

def _trials(out: Path) -> list[dict]:
    with (out / "trials.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def smoke_study(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """`rover-sim calibrate --smoke`: 2 trials on seed 1, once for the module's tests."""
    root = tmp_path_factory.mktemp("calibrate")
    (root / "space.toml").write_text(SMOKE_SPACE)
    out = root / "study"
    result = rover_sim("calibrate", root / "space.toml", "--out", out, "--trials", "2",
                       "--seeds", "1", "--smoke", "--jobs", "2")
    assert result.returncode == 0, result.stderr
    return out, result


def test_a_smoke_study_writes_its_trials_best_report_and_figures(smoke_study):
    out, result = smoke_study
    rows = _trials(out)
    assert [r["number"] for r in rows] == ["0", "1"]
    assert all(r["state"] == "COMPLETE" and r["seeds"] == "1" for r in rows)
    for r in rows:
        assert 4.0 <= float(r["controller_bandwidth_rad_s"]) <= 10.0
        assert float(r["value"]) == pytest.approx(sum(
            float(r[f"group_{g}"]) for g in objective.GROUPS))
    assert sum(k.startswith("d_t1_") for k in rows[0]) == 24
    best = json.loads((out / "best.json").read_text())
    winner = min(rows, key=lambda r: float(r["value"]))
    assert best == {"timestep_s": 0.0025,
                    "controller_bandwidth_rad_s": float(winner["controller_bandwidth_rad_s"]),
                    "sand_depth_m": float(winner["sand_depth_m"])}
    report = (out / "report.md").read_text()
    assert f"Trial {winner['number']}: value" in report and "trials per hour" in report
    for name in ("optimisation_history.png", "param_importances.png", "slices.png"):
        assert (out / name).read_bytes().startswith(b"\x89PNG"), name
    assert result.stderr.count("calibrate: trial ") == 2 and "ETA" in result.stderr
    assert json.loads(result.stdout)["best"] == best
    assert not (out / "work").exists()


def test_a_finished_study_is_not_rerun_and_other_settings_are_refused(smoke_study):
    out, _ = smoke_study
    space = out.parent / "space.toml"
    again = rover_sim("calibrate", space, "--out", out, "--trials", "2", "--seeds", "1",
                      "--smoke")
    assert again.returncode == 0 and "2 of 2 trials done" in again.stderr
    assert "calibrate: trial" not in again.stderr and len(_trials(out)) == 2
    other = rover_sim("calibrate", space, "--out", out, "--trials", "2", "--seeds", "1,2",
                      "--smoke")
    assert other.returncode == 2 and "holds a study of other settings (seeds 1 there, 1,2 " \
        "given)" in other.stderr and other.stderr.count("\n") == 1


def test_a_study_of_other_settings_is_refused_saying_each_setting_there_and_given(tmp_path):
    """A resume with other settings names each, with the study's value and the one given (it
    said "run_set differ": neither --smoke nor what the study was made with)."""
    from experiments.calibrate.study import StudyDirError, open_dir, study_settings

    out = tmp_path / "study"
    assert open_dir(out, study_settings("[params]\n", [1], "tpe", "smoke")) is False
    before = (out / "study.json").read_bytes()
    assert open_dir(out, study_settings("[params]\n", [1], "tpe", "smoke")) is True
    with pytest.raises(StudyDirError) as error:
        open_dir(out, study_settings("[other]\n", [1, 2], "cmaes", "reduced"))
    assert error.value.describe("--out x") == (
        "--out x holds a study of other settings (seeds 1 there, 1,2 given; sampler tpe there, "
        "cmaes given; run set smoke there, reduced given; another space, its text in "
        "study.json); give the same ones to continue it, or a new directory")
    assert (out / "study.json").read_bytes() == before


def test_run_takes_the_best_point_as_a_set_file(smoke_study, tmp_path):
    out, _ = smoke_study
    best = json.loads((out / "best.json").read_text())
    result = rover_sim("run", "--path", "straight", "--speed", "1500", "--quiet", "--out",
                       tmp_path / "run", "--set-file", out / "best.json")
    assert result.returncode == 0, result.stderr
    config = json.loads((tmp_path / "run" / "run.json").read_text())["config"]
    assert config["controller_bandwidth_rad_s"] == best["controller_bandwidth_rad_s"]
    assert config["soil"]["sand_depth_m"] == best["sand_depth_m"]
    assert config["timestep_s"] == 0.0025


@pytest.mark.parametrize(("content", "words"), [
    ('{"bogus": 1}', "unknown parameter 'bogus'"),
    ("[1, 2]", "expected a table of parameters"),
    ("not json", "not valid JSON"),
    ('{"chassis_mass_kg": 99}', "chassis_mass_kg must be a finite number in [12, 33.5]"),
])
def test_a_bad_set_file_is_one_line(tmp_path, content, words):
    path = tmp_path / "p.json"
    path.write_text(content)
    for command in (["run", "--path", "straight", "--speed", "200", "--out", tmp_path / "r"],
                    ["reproduce", "--out", tmp_path / "rp", "--smoke"]):
        result = rover_sim(*command, "--set-file", path)
        assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
        assert f"--set-file {path}: {words}" in result.stderr
    assert not (tmp_path / "r").exists() and not (tmp_path / "rp.partial").exists()


@pytest.mark.parametrize(("name", "content", "key"), [
    ("p.json", '{"bekker_n": 1.0, "bekker_n": 1.2}', "bekker_n"),  # json.loads kept the last
    ("p.json", '{"soil": {"bekker_n": 1.0, "bekker_n": 1.2}}', "bekker_n"),
    ("p.toml", '"soil.bekker_n" = 1.2\n[soil]\nbekker_n = 1.0\n', "soil.bekker_n"),
])
def test_a_set_file_that_gives_a_parameter_twice_is_one_line(tmp_path, name, content, key):
    """A key given twice is refused as --set refuses it, not the last value silently kept."""
    path = tmp_path / name
    path.write_text(content)
    result = rover_sim("run", "--path", "straight", "--speed", "200", "--out", tmp_path / "r",
                       "--set-file", path)
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        f"rover-sim run: error: --set-file {path}: {key} is given twice"]
    assert not (tmp_path / "r").exists()


def test_a_set_file_and_an_option_of_one_parameter_name_the_file(tmp_path):
    """It said "--set speed_mm_s and --speed set the same parameter": no --set was given."""
    path = tmp_path / "p.json"
    path.write_text('{"speed_mm_s": 100}')
    result = rover_sim("run", "--path", "straight", "--speed", "200", "--out", tmp_path / "r",
                       "--set-file", path)
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        f"rover-sim run: error: --set-file {path} (speed_mm_s) and --speed set the same "
        "parameter: give one"]
    assert not (tmp_path / "r").exists()


def test_a_set_file_and_set_of_one_parameter_are_refused(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[soil]\nsand_depth_m = 0.025\n")
    result = rover_sim("run", "--path", "straight", "--speed", "200", "--out", tmp_path / "r",
                       "--set-file", path, "--set", "sand_depth_m=0.03")
    assert result.returncode == 2
    assert "(soil.sand_depth_m) and --set sand_depth_m=0.03 set the same parameter" in \
        result.stderr


def test_a_sweep_adds_the_set_file_to_its_fixed_table(tmp_path):
    from experiments.calibrate.set_file import sweep_spec_with
    from experiments.sweep.spec import read_spec

    params = tmp_path / "best.json"
    params.write_text('{"controller_bandwidth_rad_s": 6.5, "soil.sand_depth_m": 0.025}')
    text = sweep_spec_with('[grid]\nspeed_mm_s = [100, 500]\n"soil.preset" = ["track"]\n',
                           params, "s.toml")
    spec = read_spec(text)
    assert spec.fixed == {"controller_bandwidth_rad_s": 6.5, "soil.sand_depth_m": 0.025}
    assert spec.grid == {"speed_mm_s": [100, 500], "soil.preset": ["track"]}
    with pytest.raises(ValueError, match=r"sand_depth_m is also in s.toml's \[fixed\]"):
        sweep_spec_with("[grid]\nspeed_mm_s = [100]\n[fixed]\nsand_depth_m = 0.02\n", params,
                        "s.toml")


@pytest.mark.parametrize("stop", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_a_study_killed_mid_trial_resumes_losing_and_repeating_no_trial(tmp_path, stop):
    """SIGKILL (or SIGTERM, handled as Ctrl-C) of the command while its second trial runs (one
    of its runs saved), then the same command: the first trial is kept, the second's point is
    run again (its saved run reused) as trial 2, the cut trial 1 is failed and not counted."""
    (tmp_path / "space.toml").write_text(SMOKE_SPACE)
    out = tmp_path / "study"
    command = [sys.executable, "-m", "cli", "calibrate", str(tmp_path / "space.toml"), "--out",
               str(out), "--trials", "2", "--seeds", "1", "--smoke", "--jobs", "1"]
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env={**os.environ, "MUJOCO_GL": "disable"})
    try:
        deadline = time.monotonic() + 400
        while time.monotonic() < deadline and proc.poll() is None:
            one_done = (out / "trials.csv").exists() and len(_trials(out)) == 1
            if one_done and list(out.glob("work/*/seed_1/*/run.json")):
                break
            time.sleep(0.2)
        assert proc.poll() is None, "the study ended before it could be killed"
        os.kill(proc.pid, stop)
        status = proc.wait(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    assert status == -stop if stop == signal.SIGKILL else status == 128 + stop
    first = _trials(out)
    assert len(first) == 1
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    if stop == signal.SIGKILL:  # left RUNNING: retired on the next start
        assert "trial(s) 1 interrupted, re-queued" in result.stderr
    else:  # retired as it stopped
        assert "0 of 2 trials done" not in result.stderr and "(resumed)" in result.stderr
    rows = _trials(out)
    assert [r["number"] for r in rows] == ["0", "2"] and rows[0] == first[0]
    assert rows[1]["retry_of"] == "1" and rows[1]["state"] == "COMPLETE"
    from experiments.calibrate.study import load_study

    trials = load_study(out, "tpe", 2, False).get_trials()
    assert [t.state.name for t in trials] == ["COMPLETE", "FAIL", "COMPLETE"]
    assert trials[1].user_attrs["orphaned"] == "interrupted"
    assert trials[2].params == trials[1].params != trials[0].params
    assert not (out / "work").exists()


def test_a_trial_whose_runs_fail_is_counted_with_its_reason(tmp_path, monkeypatch):
    from experiments.calibrate import study as study_module

    def failing(seeds, overrides, run_set, work, executor):
        raise ValueError("runs failed: t1_winding_500_1 (physics diverged)")

    monkeypatch.setattr(study_module, "simulate_seeds", failing)
    space = parse_space(SMOKE_SPACE, where="s")
    log = io.StringIO()
    study_module.run_study(space, SMOKE_SPACE, tmp_path / "s", None, trials=2, seeds=[1],
                           run_set="smoke", log=log)
    rows = _trials(tmp_path / "s")
    assert [(r["state"], r["reason"]) for r in rows] == [
        ("FAIL", "runs failed: t1_winding_500_1 (physics diverged)")] * 2
    assert "fail: runs failed" in log.getvalue() and not (tmp_path / "s" / "best.json").exists()
    assert "No trial is complete yet" in (tmp_path / "s" / "report.md").read_text()


def test_the_cost_benchmark_runs_and_prints_trials_per_hour(tmp_path):
    """At its smallest (one smoke trial); its figures are printed, never asserted."""
    (tmp_path / "space.toml").write_text(SMOKE_SPACE)
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "calibrate_cost.py"),
                           "--run-set", "smoke", "--trials", "1", "--jobs", "2", "--space",
                           str(tmp_path / "space.toml")], capture_output=True, text=True,
                          timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "trials per hour" in done.stdout and "s simulated per seed" in done.stdout


def test_a_sweep_refuses_a_set_file_that_repeats_its_spec_in_one_line(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('[grid]\nspeed_mm_s = [1500]\n[fixed]\nsand_depth_m = 0.02\n')
    params = tmp_path / "best.json"
    params.write_text('{"soil.sand_depth_m": 0.025}')
    result = rover_sim("sweep", spec, "--out", tmp_path / "sweep", "--set-file", params)
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert f"--set-file {params}: soil.sand_depth_m is also in {spec}'s [fixed]" in \
        result.stderr
    assert not (tmp_path / "sweep").exists()


@pytest.mark.parametrize(("line", "error"), [
    ("garbage", "line 1 is not an Optuna operation"),  # Optuna appended after it
    ('{"junk": 1}', "line 1 is not an Optuna operation"),  # KeyError: a traceback
    ('{"op_code": "0"}', "line 1 is not an Optuna operation"),
    ('{"op_code": 99}', "AssertionError: Should not reach."),  # Optuna's replay; a traceback
])
def test_a_journal_optuna_cannot_read_is_one_line_and_kept(tmp_path, line, error):
    from experiments.calibrate.study import study_settings

    space = tmp_path / "space.toml"
    text = '[params.bekker_n]\nlow = 0.5\nhigh = 1.0\nsource = "test"\n'
    space.write_text(text)
    out = tmp_path / "study"
    out.mkdir()
    (out / "study.json").write_text(json.dumps(study_settings(text, [1], "tpe", "smoke")))
    (out / "journal.log").write_text(line + "\n")
    result = rover_sim("calibrate", space, "--out", out, "--trials", "1", "--seeds", "1",
                       "--smoke")
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        f"rover-sim calibrate: error: --out {out} holds a journal.log that Optuna cannot read "
        f"({error}); give a new directory"]
    assert (out / "journal.log").read_text() == line + "\n"


def test_a_study_json_that_is_no_object_is_one_line(tmp_path):
    """study.json holding [] once reached settings.get: AttributeError, a traceback."""
    space = tmp_path / "space.toml"
    space.write_text('[params.bekker_n]\nlow = 0.5\nhigh = 1.0\nsource = "test"\n')
    out = tmp_path / "study"
    out.mkdir()
    (out / "study.json").write_text("[]")
    result = rover_sim("calibrate", space, "--out", out, "--trials", "1", "--seeds", "1",
                       "--smoke")
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        f"rover-sim calibrate: error: --out {out} holds a study.json that is no study's (not an "
        "object); give a new directory"]
    assert (out / "study.json").read_text() == "[]"
