"""The soil model is honest physics: the rig against an independent solution of the same
equations and against Bekker's closed form, multi-pass, a thin layer, lateral force, energy,
the time step; and the plugin as MuJoCo extends itself (state, reset, batch, a saved model)."""

from __future__ import annotations

import ctypes
import dataclasses
import json
import math

import mujoco
import mujoco.batch
import numpy as np
import pytest

import wong_reece
from conftest import rover_sim
from rover_sim import load_model
from rover_sim.config import RunConfig
from rover_sim.episode import Episode
from rover_sim.runner import simulate
from rover_sim.soil import LIBRARY
from rover_sim.soil.attach import (
    SENSOR_COLUMNS,
    WHEEL_STATE_NAMES,
    WHEEL_STATES,
    decode_soil,
    soil_columns,
)
from rover_sim.soil.presets import PARAMETERS, PRESETS, SoilConfig
from rover_sim.wheel_rig import RigConfig, build_rig, pioneer_wheel, run_rig

W = 64.0  # N: a quarter of the rover
R, B, _ = pioneer_wheel()


def reference(preset: str, slip: float, **overrides) -> wong_reece.Steady:
    p = {**PRESETS[preset], **overrides}
    return wong_reece.solve(r=R, b=B, load_n=W, slip=slip, n=p["bekker_n"], kc=p["bekker_kc"],
                            kphi=p["bekker_kphi"], c=p["cohesion_pa"],
                            phi_deg=p["friction_angle_deg"], K=p["shear_modulus_m"],
                            c1=p["wong_c1"], c2=p["wong_c2"])


@pytest.mark.parametrize("preset", ["lll-dry-sand", "lete-sand"])
@pytest.mark.parametrize("slip", [0.0, 0.1, 0.2, 0.5, -0.2])
def test_rig_agrees_with_an_independent_steady_state_solution(preset, slip):
    """Fresh deep sand: sinkage and torque within 15 %, drawbar pull within 15 % + 0.03 W."""
    rig = run_rig(RigConfig(soil=SoilConfig(preset=preset), load_n=W, slip=slip))
    ref = reference(preset, slip)
    assert rig["normal_load_n"] == pytest.approx(W, rel=0.01)
    assert rig["sinkage_m"] == pytest.approx(ref.sinkage_m, rel=0.15)
    assert rig["driving_torque_nm"] == pytest.approx(ref.driving_torque_nm, rel=0.15)
    assert abs(rig["drawbar_pull_n"] - ref.drawbar_pull_n) <= (
        0.15 * abs(ref.drawbar_pull_n) + 0.03 * W)


def test_drawbar_pull_rises_with_slip_as_the_field_plots_it():
    pulls = [run_rig(RigConfig(soil=SoilConfig(preset="lll-dry-sand"), slip=s))["drawbar_pull_n"]
             for s in (-0.2, 0.0, 0.1, 0.2, 0.5)]
    assert pulls == sorted(pulls) and pulls[1] < 0 < pulls[-1]  # resisted towed, pulls at slip


# Bekker's distribution: normal stress k z^n on the front half only, no shear (c = phi = 0,
# theta_m = 0). Wong-Reece with c1 = c2 = 0 is exactly that.
BEKKER = {"wong_c1": 0.0, "wong_c2": 0.0, "cohesion_pa": 0.0, "friction_angle_deg": 0.0}


@pytest.mark.parametrize("preset", ["lll-dry-sand", "lete-sand"])
def test_static_sinkage_and_compaction_resistance_are_bekkers(preset):
    rig = run_rig(RigConfig(soil=SoilConfig(preset=preset, **BEKKER), load_n=W, slip=0.0))
    p = PRESETS[preset]
    z0, rc = wong_reece.bekker(r=R, b=B, load_n=W, n=p["bekker_n"], kc=p["bekker_kc"],
                               kphi=p["bekker_kphi"])
    exact = reference(preset, 0.0, **BEKKER)  # the same stress without the x^2 = D z chord
    # within the plugin's quadrature: 3 Gauss nodes on a stress (theta_f - theta)^n at entry
    tolerance = 0.01 if p["bekker_n"] >= 1 else 0.04
    assert rig["sinkage_m"] == pytest.approx(exact.sinkage_m, rel=tolerance)
    assert -rig["drawbar_pull_n"] == pytest.approx(-exact.drawbar_pull_n, rel=2 * tolerance)
    # Bekker's small-sinkage closed form, within its approximation (z0 / D < 0.12 here)
    assert rig["sinkage_m"] == pytest.approx(z0, rel=0.06)
    assert -rig["drawbar_pull_n"] == pytest.approx(rc, rel=0.08)
    assert rig["driving_torque_nm"] == pytest.approx(0.0, abs=1e-9)  # no shear, no torque


def test_a_second_pass_in_the_rut_sinks_less_and_resists_less():
    """Multi-pass: the rear wheel in the front wheel's rut sinks less, needs less torque at the
    same slip and pulls more (the compacted sand of the rut is stronger)."""
    first, second = run_rig(RigConfig(soil=SoilConfig(preset="lll-dry-sand"), slip=0.1,
                                      passes=2))["passes"]
    assert second["sinkage_m"] < 0.5 * first["sinkage_m"]
    assert second["driving_torque_nm"] < first["driving_torque_nm"]
    assert second["drawbar_pull_n"] > first["drawbar_pull_n"]
    towed = run_rig(RigConfig(soil=SoilConfig(preset="lll-dry-sand"), slip=0.0, passes=2))
    assert towed["passes"][1]["drawbar_pull_n"] > towed["passes"][0]["drawbar_pull_n"]


def test_a_thin_layer_over_the_floor_bottoms_out():
    deep = run_rig(RigConfig(soil=SoilConfig(preset="lll-dry-sand"), slip=0.1))
    thin = run_rig(RigConfig(soil=SoilConfig(preset="lll-dry-sand", sand_depth_m=0.006),
                             slip=0.1))
    assert deep["sinkage_m"] > 0.02
    assert thin["sinkage_m"] == pytest.approx(0.006, abs=0.0015)  # on the floor
    assert thin["normal_load_n"] < 0.8 * W  # the floor carries the rest


def test_lateral_force_grows_with_slip_angle_and_stays_bounded():
    soil = SoilConfig(preset="lll-dry-sand")
    angles = (0.0, 5.0, 10.0, 20.0, 40.0, 60.0)
    side = [run_rig(RigConfig(soil=soil, slip=0.1, slip_angle_deg=a))["side_force_n"]
            for a in angles]
    magnitude = np.abs(side)
    assert magnitude[0] < 1e-6 and np.all(np.diff(magnitude) > 0)
    # it opposes the lateral slip: a wheel yawed left (+) slides to its right, pushed left
    assert all(f > 0 for f in side[1:])
    # saturated: the last doubling of the angle adds little, and it stays below the load
    assert magnitude[-1] < 1.3 * magnitude[-2] and magnitude[-1] < W


def test_a_wheel_pushed_without_torque_slows_down():
    """No energy from nothing: a free wheel launched over the sand, no motor, no drive, never
    has more mechanical energy than it started with, and comes to rest (the soil's own elastic
    energy, not counted by MuJoCo, is all the mechanical energy may borrow, a few mJ)."""
    config = RigConfig(soil=SoilConfig(preset="lll-dry-sand"), load_n=W)
    model = build_rig(config).compile()
    model.actuator_gainprm[:] = 0.0  # no servos: the carriage and the wheel are free
    model.actuator_biasprm[:] = 0.0
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    data = mujoco.MjData(model)
    data.qvel[model.joint("travel").dofadr[0]] = 0.3
    data.qvel[model.joint("spin").dofadr[0]] = 0.3 / R
    mujoco.mj_forward(model, data)
    energy = []
    for _ in range(400):
        mujoco.mj_step(model, data, 10)
        energy.append(data.energy.sum())
    energy = np.array(energy)
    assert energy.max() <= energy[0] + 0.005
    # never gains on its way to rest: against the counted energy's highest over one swing of the
    # wheel on its shear spring (about 0.17 s), with which it trades the uncounted elastic energy
    assert np.all(energy[100:] <= energy[50:70].max() + 0.005)
    assert abs(data.qvel[model.joint("travel").dofadr[0]]) < 0.01  # at rest
    assert energy[0] - energy[-1] > 0.5 * 0.5 * 0.3**2 * (W / 9.81)  # most of it dissipated


@pytest.mark.parametrize("preset", ["lll-dry-sand", "lete-sand", "track"])
def test_results_hardly_change_between_2_5_and_5_ms_steps(preset):
    for slip in (0.0, 0.2, 0.5):
        a, b = (run_rig(RigConfig(soil=SoilConfig(preset=preset), slip=slip, timestep_s=dt))
                for dt in (0.0025, 0.005))
        for key in ("sinkage_m", "driving_torque_nm"):
            assert a[key] == pytest.approx(b[key], rel=0.05), (preset, slip, key)
        assert abs(a["drawbar_pull_n"] - b["drawbar_pull_n"]) <= 0.05 * abs(
            a["drawbar_pull_n"]) + 0.005 * W


def test_the_same_rig_run_gives_the_same_bytes():
    config = RigConfig(soil=SoilConfig(preset="track"), slip=0.3, passes=2)
    assert json.dumps(run_rig(config)) == json.dumps(run_rig(config))


# --- the plugin as MuJoCo extends itself ------------------------------------------------------

@pytest.fixture(scope="module")
def driven():
    """The rover on the track after 2 s of driving (its ruts, its wheels' slip states)."""
    episode = Episode.build(RunConfig(), seed=3)
    for _ in range(200):
        episode.physics.control_step(np.array([0.4, 0.4, 0.5, 0.5]))
    return episode.physics


def test_the_soil_state_round_trips_through_mj_get_and_set_state(driven):
    m, d = driven.model, driven.data
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state, kind)
    assert driven.ruts().max() > 0.01  # the wheels left ruts, and they are in that state
    runs = []
    for _ in range(2):
        copy = mujoco.MjData(m)
        mujoco.mj_setState(m, copy, state, kind)
        mujoco.mj_step(m, copy, 300)
        runs.append((copy.qpos.copy(), copy.plugin_state.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_a_reset_starts_on_fresh_sand(driven):
    m = driven.model
    data = mujoco.MjData(m)
    data.plugin_state[:] = driven.data.plugin_state
    mujoco.mj_resetData(m, data)
    grid = driven.rut_grid
    assert grid.read(m, data).max() == 0.0
    wheels = data.plugin_state[:WHEEL_STATES * grid.nwheel].reshape(grid.nwheel, WHEEL_STATES)
    at_rest = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]  # no slip, travelling ahead, no contact, no floor
    # load, none of it back
    np.testing.assert_array_equal(wheels, [at_rest] * grid.nwheel)
    assert m.npluginstate == WHEEL_STATES * grid.nwheel + grid.nx * grid.ny


def test_batch_stepping_sees_the_soil(driven):
    """mujoco.batch steps copies with their soil: equal to serial stepping, ruts included."""
    m, d = driven.model, driven.data
    batch = mujoco.batch.Batch(m, nsim=2, nthread=2)
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state, kind)
    for i in range(2):
        data = batch.get_data(i)
        mujoco.mj_setState(m, data, state, kind)
        batch.bind("qpos")[i] = data.qpos
        batch.bind("qvel")[i] = data.qvel
        batch.bind("plugin_state")[i] = data.plugin_state
        batch.bind("ctrl")[i] = data.ctrl
        batch.bind("qacc_warmstart")[i] = data.qacc_warmstart  # the floor contact's solver start
    batch.step(nstep=100)
    serial = mujoco.MjData(m)
    mujoco.mj_setState(m, serial, state, kind)
    mujoco.mj_step(m, serial, 100)
    for i in range(2):
        np.testing.assert_allclose(batch.bind("qpos")[i], serial.qpos, atol=1e-12)
        np.testing.assert_allclose(batch.bind("plugin_state")[i], serial.plugin_state, atol=1e-12)


def test_a_saved_model_steps_with_its_soil(tmp_path):
    """A run's model.xml, loaded alone, has its soil: the sand carries most of the rover (the
    floor under the 2 cm layer the rest, where a tyre reaches it), and it steps like the run."""
    episode = Episode.build(RunConfig(), seed=2)
    path = tmp_path / "model.xml"
    path.write_text(episode.physics.to_xml())
    model, data = load_model(path)
    assert model.nplugin == 1
    mujoco.mj_step(model, data, 500)
    loads = decode_soil(data.sensordata[None, :], soil_columns(model))["load"][0]
    floor = sum(_normal_force(model, data, i) for i in range(data.ncon))
    weight = model.body_subtreemass[1] * 9.81
    assert loads.sum() + floor == pytest.approx(weight, rel=0.1)
    assert loads.sum() > 0.5 * weight
    run = episode.physics
    mujoco.mj_step(run.model, run.data, 500)
    np.testing.assert_allclose(data.qpos, run.data.qpos, atol=1e-4)


def _normal_force(model, data, i: int) -> float:
    force = np.zeros(6)
    mujoco.mj_contactForce(model, data, i, force)
    return float(force[0])


def test_a_plain_mujoco_import_loads_a_saved_model(tmp_path):
    """The mujoco.plugins entry point: `import mujoco` alone registers the soil."""
    path = tmp_path / "model.xml"
    path.write_text(Episode.build(RunConfig(), seed=2).physics.to_xml())
    code = (f"import mujoco; m = mujoco.MjModel.from_xml_path({str(path)!r}); "
            "d = mujoco.MjData(m); mujoco.mj_step(m, d, 10); print(m.nplugin)")
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "1", out.stderr


@pytest.mark.parametrize("setting, needle", [
    ("bekker_n=0", "bekker_n must be a finite number in (0, 2]"),
    ("friction_angle_deg=61", "friction_angle_deg must be a finite number in [0, 60)"),
    ("shear_modulus_m=0", "shear_modulus_m must be a finite number > 0"),
    ("sand_depth_m=-0.01", "sand_depth_m must be a finite number > 0"),
    ("hump_residual=1.5", "hump_residual must be a finite number in (0, 1]"),
    ("wong_c1=0.8", "wong_c1 + wong_c2 must be at most 1"),
])
def test_out_of_range_soil_parameters_are_one_line(tmp_path, setting, needle):
    for command in (["run", "--path", "straight", "--speed", "500", "--out", tmp_path / "r"],
                    ["wheel-rig", "--load-n", "64", "--slip", "0.1"]):
        out = rover_sim(*command, "--set", setting)
        lines = out.stderr.strip().splitlines()
        assert out.returncode == 2 and len(lines) == 1 and needle in lines[0], out.stderr


def test_every_soil_parameter_is_in_run_json(tmp_path):
    out = rover_sim("run", "--path", "straight", "--speed", "1500", "--soil", "lete-sand",
                    "--set", "bekker_n=0.9", "--out", tmp_path / "r", "--quiet")
    assert out.returncode == 0, out.stderr
    info = json.loads((tmp_path / "r" / "run.json").read_text())
    fields = {f.name for f in dataclasses.fields(SoilConfig)}
    assert set(info["soil"]) == fields
    assert info["soil"]["preset"] == "lete-sand" and info["soil"]["bekker_n"] == 0.9
    assert info["soil"]["bekker_kphi"] == PRESETS["lete-sand"]["bekker_kphi"]


def test_the_rig_command_prints_json_and_writes_curves(tmp_path):
    one = rover_sim("wheel-rig", "--soil", "lete-sand", "--load-n", "64", "--slip", "0.2",
                    "--json")
    assert one.returncode == 0, one.stderr
    result = json.loads(one.stdout.strip().splitlines()[-1])
    for key in ("slip", "load_n", "sinkage_m", "drawbar_pull_n", "driving_torque_nm",
                "side_force_n", "physics_steps"):
        assert key in result
    assert result["slip"] == 0.2 and result["soil"]["preset"] == "lete-sand"
    passes = json.loads(rover_sim("wheel-rig", "--load-n", "64", "--slip", "0.1", "--passes",
                                  "2", "--json").stdout.strip().splitlines()[-1])
    assert len(passes["passes"]) == 2 and passes["sinkage_m"] == passes["passes"][1]["sinkage_m"]
    refused = rover_sim("wheel-rig", "--load-n", "64", "--slip", "0,0.2")
    assert refused.returncode == 2 and "--out" in refused.stderr
    out = tmp_path / "curves"
    listed = rover_sim("wheel-rig", "--load-n", "64", "--slip", "0,0.2,0.4", "--out", out)
    assert listed.returncode == 0, listed.stderr
    rows = (out / "curves.csv").read_text().splitlines()
    assert rows[0].startswith("slip,load_n,sinkage_m,drawbar_pull_n") and len(rows) == 4
    assert (out / "curves.png").read_bytes()[:4] == b"\x89PNG"


# --- the plugin holds its own boundary ----------------------------------------------------------

def _plugin_lists() -> dict:
    """The plugin's slot and parameter lists as compiled (soil.h), through its exported
    ``rover_soil_*`` functions."""
    lib = ctypes.CDLL(str(LIBRARY))  # the library register() loaded: the same handle
    for name in ("rover_soil_state_name", "rover_soil_sensor_name", "rover_soil_parameter"):
        getattr(lib, name).restype = ctypes.c_char_p

    def names(function) -> tuple[str, ...]:
        out = []
        while (name := function(len(out))) is not None:
            out.append(name.decode())
        return tuple(out)

    parameters = {}
    unit, low, high = ctypes.c_char_p(), ctypes.c_double(), ctypes.c_double()
    low_open, high_open = ctypes.c_int(), ctypes.c_int()
    while (name := lib.rover_soil_parameter(len(parameters), ctypes.byref(unit), ctypes.byref(low),
                                            ctypes.byref(high), ctypes.byref(low_open),
                                            ctypes.byref(high_open))) is not None:
        parameters[name.decode()] = (unit.value.decode(), low.value,
                                     None if math.isinf(high.value) else high.value,
                                     bool(low_open.value), bool(high_open.value))
    return {"states": names(lib.rover_soil_state_name),
            "sensor": names(lib.rover_soil_sensor_name), "parameters": parameters}


def test_the_plugin_names_its_slots_as_attach_does():
    lists = _plugin_lists()
    assert lists["states"] == WHEEL_STATE_NAMES and len(WHEEL_STATE_NAMES) == WHEEL_STATES == 6
    assert lists["sensor"] == SENSOR_COLUMNS


def test_the_plugin_checks_every_soil_parameter_in_pythons_range():
    """The C twin of ``PARAMETERS``: every soil parameter but the sand's depth (the plugin sees
    it only as floor_z), in the same order, unit and range (rut_cell_m as the grid's cell)."""
    python = {k: v for k, v in PARAMETERS.items() if k != "sand_depth_m"}
    c = _plugin_lists()["parameters"]
    assert list(c) == list(python) and c == python


@pytest.fixture(scope="module")
def rig_spec_xml():
    """The rig's model as a saved model.xml says it (text), and its soil config."""
    spec = build_rig(RigConfig(soil=SoilConfig(preset="track")))
    return spec.to_xml(), dict(spec.plugins[0].config)


@pytest.mark.parametrize("key, value, needle", [
    ("bekker_kphi", "-5", "bekker_kphi must be a finite number > 0 N/m^(n+2), got '-5'"),
    ("friction_angle_deg", "95", "friction_angle_deg must be a finite number in [0, 60) deg"),
    ("bekker_n", "nan", "bekker_n must be a finite number in (0, 2], got 'nan'"),
    ("hump_residual", "0x1", "hump_residual must be a finite number in (0, 1], got '0x1'"),
    ("damping_pa_s_m", "1e5x", "damping_pa_s_m must be a finite number >= 0 Pa s/m"),
    ("wong_c2", "0.9", "wong_c1 + wong_c2 must be at most 1"),
    ("grid", "-2.6 -0.3 261 31 0.5", "rut_cell_m must be a finite number in [0.005, 0.05] m"),
    ("grid", "-2.6 -0.3 1e9 31 0.02", "'grid' must be 'x0 y0 nx ny cell'"),
    ("grid", "-2.6 -0.3 100000 100000 0.02", "at most 10000000 in all"),
    ("floor_z", "inf", "config 'floor_z' must be a finite number"),
])
def test_a_saved_model_with_a_bad_soil_value_is_refused_naming_it(rig_spec_xml, key, value,
                                                                   needle):
    """What plain MuJoCo loads (a model.xml edited by hand) is checked by the plugin itself,
    as Python checks it: the error names the attribute and its range."""
    xml, config = rig_spec_xml
    old = f'key="{key}" value="{config[key]}"'
    assert old in xml
    with pytest.raises(ValueError) as refused:
        mujoco.MjModel.from_xml_string(xml.replace(old, f'key="{key}" value="{value}"'))
    assert needle in str(refused.value)
    assert mujoco.MjModel.from_xml_string(xml).nplugin == 1  # the unedited text loads


def test_theta_m_stays_within_the_contact_when_braking():
    """theta_m = (c1 + c2 s) theta_f is held in [0, theta_f]: with c1 = 0 every braking slip
    (s < 0) puts it at the contact's rear end, so c2 = 1 brakes exactly as c2 = 0 does."""
    def braked(c2: float) -> dict:
        soil = SoilConfig(preset="lll-dry-sand", wong_c1=0.0, wong_c2=c2)
        return run_rig(RigConfig(soil=soil, slip=-0.3, length_m=0.5))

    free, clamped = braked(0.0), braked(1.0)
    assert json.dumps(free) == json.dumps(clamped)
    assert free["sinkage_m"] > 0.01 and free["drawbar_pull_n"] < 0  # a braked wheel in contact


class _Warnings:
    """MuJoCo's warning texts while in use (the user handler, restored after)."""

    def __enter__(self) -> list[str]:
        self.previous, self.messages = mujoco.get_mju_user_warning(), []
        mujoco.set_mju_user_warning(self.messages.append)
        return self.messages

    def __exit__(self, *exc) -> None:
        mujoco.set_mju_user_warning(self.previous)


def test_a_non_finite_wheel_state_gives_no_soil_force_and_a_warning(driven):
    """NaN in one wheel's slip state, or in the rut under it: that wheel alone has no soil force
    (the others are untouched), MuJoCo warns once naming it, and the next step restarts its
    states on finite sand; NaN in a wheel's pose: no soil force and MuJoCo's bad-qpos warning."""
    m = driven.model
    columns, nwheel = soil_columns(m), driven.rut_grid.nwheel
    pid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, "soil")
    adr = int(m.plugin_stateadr[pid])
    healthy = mujoco.MjData(m)
    mujoco.mj_setState(m, healthy, _state(m, driven.data), mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(m, healthy)
    loads = decode_soil(healthy.sensordata, columns)["load"][0]
    assert (loads > 0).all()
    for corrupt in ("slip", "rut"):
        data = mujoco.MjData(m)
        mujoco.mj_setState(m, data, _state(m, driven.data), mujoco.mjtState.mjSTATE_INTEGRATION)
        if corrupt == "slip":
            data.plugin_state[adr + WHEEL_STATE_NAMES.index("lateral_slip")] = np.nan
        else:
            data.plugin_state[adr + WHEEL_STATES * nwheel:] = np.nan  # every rut node
        with _Warnings() as messages:
            mujoco.mj_forward(m, data)
            soil = decode_soil(data.sensordata, columns)
            mujoco.mj_step(m, data)
        assert (soil["load"][0, 0] == 0.0) and all(
            (soil[name][0, 0] == 0.0) for name in SENSOR_COLUMNS), corrupt
        if corrupt == "slip":
            np.testing.assert_array_equal(soil["load"][0, 1:], loads[1:])
        assert len(messages) == 1 and "rover_sim.soil: wheel 'wheel_lf'" in messages[0], messages
        assert np.isfinite(data.plugin_state).all()
        mujoco.mj_forward(m, data)
        assert decode_soil(data.sensordata, columns)["load"][0, 0] > 0  # carried again
    data = mujoco.MjData(m)
    mujoco.mj_setState(m, data, _state(m, driven.data), mujoco.mjtState.mjSTATE_INTEGRATION)
    data.qpos[m.joint("lf").qposadr[0]] = np.inf
    with _Warnings() as messages:
        mujoco.mj_forward(m, data)
    assert (decode_soil(data.sensordata, columns)["load"][0] == 0.0).all()
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQPOS].number >= 1
    assert any("non-finite or huge position" in text for text in messages), messages


def _state(m, d) -> np.ndarray:
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state, kind)
    return state


@pytest.mark.parametrize("preset", ["lete-sand", "lll-dry-sand"])
def test_driving_slowly_over_flat_deep_sand_the_loads_stay_steady(preset):
    """At 50 mm/s over a flat track of deep sand each wheel carries its share, about 65 N,
    steadily: no wheel leaves the sand. The soil's rolling terms follow the travel direction,
    which a wheel leaves only once it has gone back by its contact's half-chord; before
    (2026-12-20: the larger of hub and rim speed, a direction switched on a speed) they pushed
    the rocking wheels along their motion, and on LETE sand the robot bounced off the sand
    from the first second (loads 0-2.8 kN, the chassis jumping 15 cm) and got lost."""
    config = RunConfig(path="straight", speed_mm_s=50, seed=0).with_overrides(
        {"footprints_per_m2": 0.0, "roughness_m": 0.0})
    result = simulate(dataclasses.replace(config, soil=SoilConfig(preset=preset)))
    assert result.info["status"] == "stopped"
    loads = np.stack([result.series[f"soil_load_{w}"] for w in ("lf", "lb", "rf", "rb")])
    steady = loads[:, len(loads[0]) // 10:]  # after the first tenth of the run
    assert steady.min() > 0.5 * 64.5 and steady.max() < 1.6 * 64.5, (steady.min(), steady.max())


# Open (README, "Known defects"): on LETE sand (0.3 m deep, stiff: k_phi 5.3 MN/m^(n+2), n 0.79)
# the standing Pioneer does not settle at the 5 ms step: its loads keep swinging between 0 (a
# wheel off the sand) and about 260 N, where they should come to about 65 N each. At 1 ms it
# settles (46-83 N on the rough track). The 5 ms step converged on the paper's track, not on
# this sand, whose elastic reloading (4e7 Pa/m) it resolves poorly. (Before 2026-12-20 it
# bounced at every step: the rolling terms weighed the larger of hub and rim speed and the
# travel direction switched on a speed.) Loose LLL sand settles. When it is fixed, strict xfail
# fails: drop the mark.
@pytest.mark.parametrize("preset", [
    "lll-dry-sand",
    pytest.param("lete-sand", marks=pytest.mark.xfail(
        strict=True, reason="open: at 5 ms the standing robot keeps bouncing on LETE sand")),
])
def test_the_standing_robot_settles_on_deep_sand(preset):
    config = RunConfig().with_overrides({"footprints_per_m2": 0.0, "roughness_m": 0.0})
    config = dataclasses.replace(config, soil=SoilConfig(preset=preset))
    physics = Episode.build(config, seed=0).physics
    steps = int(round(1.0 / config.timestep_s))
    physics.advance(2 * steps)  # two seconds to settle
    rows = np.empty((steps, physics.snapshot_size))
    for k in range(steps):  # then one second, every step
        physics.advance(1)
        rows[k] = physics.snapshot_view
    loads = physics.decode(rows)["soil_load"]
    assert loads.sum(axis=1) == pytest.approx(np.full(steps, loads.sum(axis=1).mean()), rel=0.05)
    assert (loads.max(axis=0) - loads.min(axis=0) < 0.2 * loads.mean(axis=0)).all(), (
        loads.min(axis=0), loads.max(axis=0))
