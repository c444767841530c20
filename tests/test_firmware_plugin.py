"""The compiled wheel firmware (rover_sim/firmware, issue 19 item 3) against the numpy one.

- The compiled laws equal controllers/' PID, CCC (four wheels and three a side) and P2OS servo
  bit for bit on inputs recorded from the numpy ones driving the robot, and the side CCC on
  inputs whose side sums depend on the order of their terms.
- The plugin's encoders are rover_sim.sensors' quantisation of the wheel angles.
- A run with ``firmware = "compiled"`` gives the numpy run's log, truth and series exactly.
- A saved model.xml with the firmware loads with plain MuJoCo and drives its wheels alone.
- Bad attributes of a hand-edited model are refused in one line naming them; fuzzed
  attributes and states (in a child process, once as built and once built with ASan and UBSan,
  as tests/test_soil_fuzz.py does the soil's) never crash it.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from controllers import WheelPlant
from controllers.side_ccc import SideCoupledController
from rover_sim.config import RunConfig
from rover_sim.episode import Episode
from rover_sim.firmware import FirmwareMode, register
from rover_sim.firmware.attach import INSTANCE, Firmware, attach_firmware
from rover_sim.model import wheel_plant
from rover_sim.runner import design_gains, simulate, wheel_controller

ROOT = Path(__file__).resolve().parents[1]
CASES = {  # name: (controller, robot)
    "pid": ("pid", "pioneer-at"),
    "ccc": ("ccc", "pioneer-at"),
    "p2os": ("p2os", "pioneer-at"),
    "side-ccc": ("ccc", "rocker-bogie"),
    "pid-6": ("pid", "rocker-bogie"),
}


def recorded_inputs(config: RunConfig, periods: int = 300):
    """The numpy controller driving the settled robot through a command profile that reaches
    saturation both ways and unequal sides: its (commanded rates, encoder angles) at every
    call and its outputs."""
    episode = Episode.build(config)
    controller = wheel_controller(config, wheel_plant(episode.physics.model))
    calls, outputs = [], []

    def law(cmd, angles):
        u = controller(cmd, angles)
        calls.append((np.array(cmd, dtype=float), np.array(angles)))
        outputs.append(np.array(u))
        return u

    n = len(config.wheels)
    episode.settle(lambda angles: law(np.zeros(n), angles))
    servo = episode.wheel_servo(law)
    for k in range(periods):
        side = 14.0 if k < 100 else (-16.0 if k < 160 else 3.0)  # rad/s: near no-load and back
        servo(np.repeat([side, 0.6 * side if k > 200 else side], n // 2))
    return episode, calls, np.array(outputs)


def compiled_outputs(episode: Episode, calls) -> np.ndarray:
    """The compiled law's outputs on the same inputs: one cycle at a time on a fresh state."""
    config = episode.config
    plant = wheel_plant(episode.physics.model)
    firmware = episode.install_firmware(design_gains(config, plant), plant)
    lib = register()
    lib.rover_firmware_cycle.argtypes = [ctypes.c_void_p, ctypes.c_int,
                                         ctypes.POINTER(ctypes.c_double)]
    state = np.zeros(firmware.layout["total"])
    pointer = state.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    n, at = firmware.sizes["n"], firmware.layout
    out = []
    for cmd, angles in calls:
        state[at["command"]:at["command"] + n] = cmd
        state[at["sample"]:at["sample"] + n] = angles
        assert lib.rover_firmware_cycle(episode.physics.data._address, firmware.instance,
                                        pointer) == 0
        out.append(state[at["duty"]:at["duty"] + n].copy())
    return np.array(out)


@pytest.mark.parametrize("case", CASES)
def test_the_compiled_laws_equal_the_numpy_controllers_on_recorded_inputs(case):
    controller, robot = CASES[case]
    # P2OS ramps its profile (300 mm/s^2): it saturates, and its stall monitor trips, on a
    # wheel held by a gearbox whose dry friction exceeds the motor's current limit (6 N m).
    jammed = {"lf": 8.0} if controller == "p2os" else {}
    config = RunConfig(controller=controller, robot=robot, seed=3).with_overrides(
        {"extra_friction_nm": jammed})
    episode, calls, expected = recorded_inputs(config)
    assert np.abs(expected).max() == 1.0  # the profile saturates: anti-windup is exercised
    if controller == "p2os":
        assert (expected[:, 0] == 0.0).sum() > 10  # stalled: the motor relaxed a while
    got = compiled_outputs(episode, calls)
    np.testing.assert_array_equal(got, expected)


def _bare_firmware(law: str, n: int, gains, plant: WheelPlant, cpr: int, dt: float):
    """A model of n free hinged wheels with motors, jointpos sensors and the firmware plugin:
    the compiled law without a robot (no soil, no episode)."""
    spec = mujoco.MjSpec()
    names = [f"w{i}" for i in range(n)]
    for i, name in enumerate(names):
        body = spec.worldbody.add_body(name=name, pos=[0.0, float(i), 0.0])
        body.add_geom(size=[0.1, 0.0, 0.0])
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0])
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        spec.add_sensor(type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                        objname=name)
    attach_firmware(spec, law, gains, plant, motors=names, phases=[0.0] * n,
                    counts_per_rev=cpr, dt=dt, servo_steps=1, control_steps=1)
    model = spec.compile()
    data = mujoco.MjData(model)
    return data, Firmware(model, data)


def test_the_compiled_side_ccc_is_bit_identical_where_the_order_of_a_sides_sum_matters():
    """Three wheels a side creeping a few encoder counts each near zero, as in the settle: the
    side means of the increments are sums whose last bit depends on their order (numpy adds in
    order, (d0 + d1) + d2). The compiled firmware once added d0 + (d1 + d2) and so differed
    from the numpy one on the rocker-bogie's seed-1 winding CCC calibration run (3 of its 6691
    servo cycles, all in the settle: S 0.02057/0.02049 numpy, 0.02042/0.02077 compiled). The
    compiled law must give the numpy controller's outputs bit for bit, held and saturated."""
    n, cpr, dt = 6, 9963, 0.01
    plant = WheelPlant()
    gains = design_gains(RunConfig(controller="ccc", robot="rocker-bogie"), plant)
    data, firmware = _bare_firmware("ccc", n, gains, plant, cpr, dt)
    numpy_law = SideCoupledController(dt, gains=gains, plant=plant, n_wheels=n)
    lib = register()
    lib.rover_firmware_cycle.argtypes = [ctypes.c_void_p, ctypes.c_int,
                                         ctypes.POINTER(ctypes.c_double)]
    state = np.zeros(firmware.layout["total"])
    pointer = state.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    at, rad = firmware.layout, 2.0 * np.pi / cpr
    rng = np.random.default_rng(7)
    got, expected, order_matters = [], [], 0
    for start in range(60):  # 60 starts of 50 servo cycles, both laws from a fresh state
        state[:] = 0.0
        numpy_law.reset()
        counts = rng.integers(-20, 21, n).astype(float)
        prev = counts * rad
        for k in range(50):
            burst = 30.0 * np.sign(np.sin(start)) if start % 3 == 0 and 10 <= k < 20 else 0.0
            cmd = np.repeat(rng.uniform(-1.0, 1.0, 2) + burst, n // 2)  # rad/s: a side alike
            counts += rng.integers(-8, 9, n) + np.floor(cmd * dt / rad)  # each wheel its own
            angles = counts * rad
            d, prev = angles - prev, angles
            for s in (d[:3], d[3:]):
                order_matters += (s[0] + s[1]) + s[2] != s[0] + (s[1] + s[2])
            state[at["command"]:at["command"] + n] = cmd
            state[at["sample"]:at["sample"] + n] = angles
            assert lib.rover_firmware_cycle(data._address, firmware.instance, pointer) == 0
            got.append(state[at["duty"]:at["duty"] + n].copy())
            expected.append(numpy_law(cmd, angles))
    got, expected = np.array(got), np.array(expected)
    assert order_matters > 200  # the inputs exercise the order of the sums
    assert 0.02 < (np.abs(expected) == 1.0).any(axis=1).mean() < 0.5  # and the anti-windup
    np.testing.assert_array_equal(got, expected)


def test_the_plugin_quantizes_the_wheel_angles_as_the_encoders_do():
    config = RunConfig(firmware=FirmwareMode.COMPILED, seed=5)
    episode = Episode.build(config)
    plant = wheel_plant(episode.physics.model)
    firmware = episode.install_firmware(design_gains(config, plant), plant)
    firmware.command[:] = [4.0, 4.0, -3.0, -3.0]
    at, n = firmware.layout, firmware.sizes["n"]
    for _ in range(20):
        episode.physics.advance(7 * firmware.sizes["servo_steps"])
        sample = firmware.state[at["sample"]:at["sample"] + n]
        # the readings after mj_step are the last step's: what the next cycle's law reads
        expected = episode.encoders.angle_list(episode.physics.wheel_angles_view)
        assert sample.tolist() == expected
    assert np.ptp(firmware.state[at["sample"]:at["sample"] + n]) > 1.0  # the wheels turned


def _compiled_episode(seed: int = 4) -> tuple[Episode, Firmware]:
    config = RunConfig(firmware=FirmwareMode.COMPILED, seed=seed)
    episode = Episode.build(config)
    plant = wheel_plant(episode.physics.model)
    return episode, episode.install_firmware(design_gains(config, plant), plant)


def test_the_record_holds_each_periods_readings_and_nothing_beyond_it():
    (one, fw_one), (batch, fw_batch) = _compiled_episode(), _compiled_episode()
    nstep = one.physics.nstep
    for firmware in (fw_one, fw_batch):
        firmware.command[:] = [5.0, 5.0, 2.0, 2.0]
    expected = []
    for _ in range(7):  # a per-period loop's copies after each mj_step
        one.physics.advance(nstep)
        expected.append(one.physics.snapshot_view.copy())
    rows = np.full((3, batch.physics.snapshot_size), -1.0)
    with fw_batch.recording(rows[1:]):  # two rows lent: periods 1 and 2, then no more
        batch.physics.advance(5 * nstep)
    batch.physics.advance(2 * nstep)
    np.testing.assert_array_equal(rows[1:], expected[:2])
    assert (rows[0] == -1.0).all()  # nothing outside the lent rows
    np.testing.assert_array_equal(batch.physics.snapshot_view, expected[-1])
    for bad in (np.zeros((2, 5)), np.zeros((2, rows.shape[1]), dtype=np.float32),
                np.zeros((rows.shape[1], 2)).T):
        with pytest.raises(ValueError, match="C-contiguous float64 array"):
            with fw_batch.recording(bad):
                pass


@pytest.mark.parametrize("case", ["pid", "ccc", "p2os", "side-ccc"])
def test_a_compiled_run_gives_the_numpy_runs_records(case):
    controller, robot = CASES[case]
    runs = {mode: simulate(RunConfig(path="winding", speed_mm_s=1500.0, controller=controller,
                                     robot=robot, seed=2, firmware=mode))
            for mode in FirmwareMode}
    python, compiled = runs[FirmwareMode.PYTHON], runs[FirmwareMode.COMPILED]
    assert python.info["physics_steps"] == compiled.info["physics_steps"]
    assert python.info["physics_steps"] * python.info["timestep_s"] > 4.5  # the whole 5 s run
    assert python.info["status"] == compiled.info["status"]
    for part in ("log", "truth", "series"):
        a, b = getattr(python, part), getattr(compiled, part)
        assert a.keys() == b.keys()
        for name in a:
            np.testing.assert_array_equal(a[name], b[name], err_msg=f"{part} {name}")
    assert python.info.get("servo_stalls") == compiled.info.get("servo_stalls")


def test_a_saved_model_with_the_firmware_loads_and_runs_alone(tmp_path):
    """The model.xml of a compiled run, in a fresh process that registers plugins only as
    ``import mujoco`` does (the pyproject's mujoco.plugins entry points): it compiles, and its
    firmware drives the wheels at the commanded rate."""
    result = simulate(RunConfig(path="straight", speed_mm_s=1500.0, seed=1,
                                firmware=FirmwareMode.COMPILED))
    path = tmp_path / "model.xml"
    path.write_text(result.model_xml)
    points = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    plugins = points["mujoco.plugins"]
    assert plugins["rover_sim_firmware"] == "rover_sim.firmware:register"
    code = f"""
import importlib, mujoco, numpy as np
for target in {sorted(plugins.values())!r}:
    module, name = target.split(":")
    getattr(importlib.import_module(module), name)()
m = mujoco.MjModel.from_xml_path({str(path)!r}); d = mujoco.MjData(m)
from rover_sim.firmware.attach import Firmware
mujoco.mj_forward(m, d)
f = Firmware(m, d)
f.command[:] = 3.0
mujoco.mj_step(m, d, 3000)
dofs = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, w)] for w in
        ("lf", "lb", "rf", "rb")]
print(m.nplugin, f.periods(), *d.qvel[dofs])
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, env={"PYTHONPATH": str(ROOT), "PATH": ""})
    assert out.returncode == 0, out.stderr[-2000:]
    nplugin, periods, *rates = out.stdout.split()
    config = RunConfig()  # 3000 steps of the run's step, a period each control period
    assert (int(nplugin), int(periods)) == (
        2, round(3000 * config.timestep_s * config.control_rate_hz))
    np.testing.assert_allclose([float(r) for r in rates], 3.0, rtol=0.05)


def _spec_with_firmware(controller: str = "pid"):
    config = RunConfig(controller=controller, firmware=FirmwareMode.COMPILED, seed=1)
    episode = Episode.build(config)
    plant = wheel_plant(episode.physics.model)
    episode.install_firmware(design_gains(config, plant), plant)
    spec = episode.physics.spec
    (plugin,) = [p for p in spec.plugins if p.name == INSTANCE]
    return spec, plugin


@pytest.mark.parametrize("key, value, needle", [
    ("kp", "-1", "'kp' must be a finite number >= 0, got '-1'"),
    ("dt", "nan", "'dt' must be a finite number in (0, 1], got 'nan'"),
    ("servo_steps", "2.5", "'servo_steps' must be a finite whole number in [1, 1e+06]"),
    ("control_steps", "15", "'control_steps' (15) must be a whole number of 'servo_steps'"),
    ("law", "lqr", "'law' must be one of pid, ccc, p2os, got 'lqr'"),
    ("phases", "0.1 0.2 0.3", "'phases' must be 4 numbers in [0, 1)"),
    ("phases", "0.1 0.2 0.3 1.0", "'phases' must be 4 numbers in [0, 1)"),
    ("wheels", "lf lb rf", "'wheels' must name an even number of 4-8 motors"),
    ("wheels", "lf lb rf chassis", "'wheels': motor 'chassis' must be an actuator on a hinge"),
    ("trans_kp", "20", "'trans_kp' is not a parameter of law 'pid'"),
])
def test_bad_attributes_are_refused_naming_them(key, value, needle):
    spec, plugin = _spec_with_firmware()
    plugin.config = {**plugin.config, key: value}
    with pytest.raises(ValueError) as error:
        mujoco.MjData(spec.compile())
    lines = [line for line in str(error.value).splitlines() if "rover_sim.firmware" in line]
    assert lines and needle in lines[0], str(error.value)


def test_the_host_view_needs_a_firmware():
    config = RunConfig(seed=1)
    episode = Episode.build(config)
    with pytest.raises(ValueError, match="no rover_sim.firmware instance"):
        Firmware(episode.physics.model, episode.physics.data)


# --- fuzzing, in a child process ----------------------------------------------------------------

SOURCES = sorted((ROOT / "rover_sim" / "firmware").glob("*.c"))
SANITIZERS = "-fsanitize=address,undefined,float-cast-overflow"
ROUNDS = 150
ATTRIBUTES: list[str] = []  # every law's attributes (the child fills it from the configurations)
GARBAGE = ["", " ", "nan", "inf", "-inf", "-1", "0", "1e400", "abc", "0x10", "1,5", "2.5",
           "1 2", "-0", "1e-300", "x" * 3000, "lf lb rf rb", "0.1 0.2 0.3 0.4"]


def _build_sanitized(out: Path) -> Path:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("no gcc: the plugin cannot be rebuilt here")
    import importlib.util

    root = Path(next(iter(importlib.util.find_spec("mujoco").submodule_search_locations)))
    (libmujoco,) = sorted(root.glob("libmujoco.so.*"))[:1]
    res = subprocess.run([gcc, "-std=c11", "-fPIC", "-shared", "-fno-math-errno",
                          "-ffp-contract=off", "-O1", "-g", "-fno-omit-frame-pointer", SANITIZERS,
                          "-fno-sanitize-recover=all", f"-I{root / 'include'}",
                          *map(str, SOURCES), "-o", str(out), f"-L{root}",
                          f"-l:{libmujoco.name}", "-lm"], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"gcc cannot build the sanitized plugin here: {res.stderr[-500:]}")
    return out


@pytest.mark.parametrize("build", ["as built", "sanitized"])
def test_fuzzed_attributes_and_states_never_break_the_plugin(build, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    library = ""
    if build == "sanitized":
        library = str(_build_sanitized(tmp_path / "librover_firmware_asan.so"))
        asan = subprocess.run(["gcc", "-print-file-name=libasan.so"], capture_output=True,
                              text=True).stdout.strip()
        env.update(LD_PRELOAD=asan, ASAN_OPTIONS="detect_leaks=0:halt_on_error=1",
                   UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    # The child sets the sanitized build as the registered one before mujoco is imported (its
    # entry point is then a no-op), then imports this module.
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            f"import rover_sim.firmware as fw; fw._handle = {'1' if library else 'None'}; "
            f"import test_firmware_plugin as t; t._child({library!r}, 23, {ROUNDS})")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, env=env, timeout=600)
    report = res.stderr[-4000:]
    assert res.returncode == 0, report
    for sign in ("runtime error", "AddressSanitizer", "UndefinedBehaviorSanitizer"):
        assert sign not in res.stderr, report
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["refused"] >= 20 and summary["accepted"] >= 20, summary
    assert summary["bad_state"] >= 10, summary
    if library:
        assert any(library in p for p in summary["libraries"]), summary["libraries"]


def _mutated(rng: np.random.Generator, config: dict[str, str]) -> tuple[dict[str, str], list]:
    """The configuration with one to three attributes replaced (garbage, a scaled or
    perturbed value, another law's attribute) or removed."""
    out = dict(config)
    keys = [str(k) for k in rng.choice(ATTRIBUTES, size=rng.integers(1, 4), replace=False)]
    for key in keys:
        pick, old = rng.integers(6), config.get(key)
        if pick == 0 or old is None:
            out[key] = str(rng.choice(GARBAGE))
        elif pick == 1:
            out.pop(key)
        elif pick == 2:
            out[key] = " ".join(repr(float(w) * float(rng.choice([-1, 0.5, 1 + 1e-9, 1e6])))
                                for w in old.split()) if old[:1] in "-.0123456789" else old
        else:  # unchanged: a set that is accepted as often as refused
            out[key] = old
    return out, keys


def _fuzz_round(rng, spec, plugin, base: dict[str, str], counts: dict) -> None:
    config, keys = _mutated(rng, base)
    plugin.config = config
    try:
        model = spec.compile()
        data = mujoco.MjData(model)
    except ValueError as error:
        lines = [x for x in str(error).splitlines() if "rover_sim.firmware:" in x]
        assert lines, str(error)
        assert "law" in keys or any(f"'{k}'" in lines[0] for k in keys), (keys, lines[0])
        counts["refused"] += 1
        return
    counts["accepted"] += 1
    firmware = Firmware(model, data)
    weird = rng.integers(3) == 0
    firmware.command[:] = rng.choice([np.nan, np.inf, 1e300, -5.0], 4) if weird else (
        rng.uniform(-20, 20, 4))
    if rng.integers(3) == 0:
        firmware.state[:4] = rng.choice([np.nan, -7.0, 1e300, 2.0**60, 3.0], 4)
        weird = True
    counts["bad_state"] += int(weird)
    mujoco.mj_step(model, data, 23)
    if not weird:
        assert np.isfinite(firmware.duty).all() and np.abs(firmware.duty).max() <= 1.0


def _child(library: str, seed: int, rounds: int) -> None:
    """Fuzzing rounds on the three laws' configurations; the counts as JSON on stdout."""
    import rover_sim.firmware

    if library:  # the sanitized build is the registered one (the caller set _handle first)
        rover_sim.firmware._handle = ctypes.CDLL(library)
    mujoco.set_mju_user_warning(lambda message: None)
    rng = np.random.default_rng(seed)
    counts = {"refused": 0, "accepted": 0, "bad_state": 0}
    specs = [_spec_with_firmware(law) for law in ("pid", "ccc", "p2os")]
    bases = [dict(plugin.config) for _, plugin in specs]
    ATTRIBUTES[:] = sorted(set().union(*bases))
    for r in range(rounds):
        spec, plugin = specs[r % 3]
        _fuzz_round(rng, spec, plugin, bases[r % 3], counts)
    maps = Path("/proc/self/maps").read_text()
    counts["libraries"] = sorted({line.split()[-1] for line in maps.splitlines()
                                  if "rover_firmware" in line or "libasan" in line})
    print(json.dumps(counts))
