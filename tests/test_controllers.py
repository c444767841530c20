"""Wheel controllers on a small numpy stand-in for the simulator (no MuJoCo).

The stand-in, :class:`FourWheelPlant`, integrates the nominal :class:`WheelPlant` per wheel at 1 ms:
DC motor with back-EMF and current limit, viscous and stick-slip Coulomb friction, encoder
quantization at CPR = 9963 and a one-control-step computation delay. The wheels are independent
(no ground coupling), which is what the controllers see of a skid-steer platform whose wheels slip.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

from controllers import (
    CCCController,
    CCCGains,
    PIDController,
    PIDGains,
    WheelController,
    WheelPlant,
    controller_names,
    design_ccc_gains,
    design_pid_gains,
    make_controller,
    stability_report,
    wheel_rates_from_twist,
)
from controllers.base import AckermannKinematics, ackermann_from_twist, side_rates_from_twist
from controllers.tuning import closed_loop_poles, discrete_plant, gain_margin, pole_radius

CPR = 9963
DT = 0.01
SUBSTEPS = 10  # 1 ms physics
PLANT = WheelPlant()


class FourWheelPlant:
    """Four independent wheel drives, state (4,) each; SI units."""

    def __init__(
        self,
        *,
        coulomb: np.ndarray | float = PLANT.coulomb_friction,
        inertia: float = PLANT.gripping_inertia,
        initial_angle: np.ndarray | float = 0.0,
        delay_steps: int = 1,
    ) -> None:
        p = PLANT
        self.coulomb = np.broadcast_to(np.asarray(coulomb, dtype=float), (4,)).copy()
        self.inertia = inertia
        self.theta = np.broadcast_to(np.asarray(initial_angle, dtype=float), (4,)).copy()
        self.omega = np.zeros(4)
        self.pending = [np.zeros(4)] * delay_steps
        self.h = DT / SUBSTEPS
        self.k_emf = p.back_emf_damping
        self.b = p.viscous_friction

    def encoder(self) -> np.ndarray:
        """(4,) measured angles (rad), quantized to 2 pi / CPR."""
        return np.floor(self.theta * CPR / (2 * math.pi)) * (2 * math.pi / CPR)

    def step(self, u: np.ndarray) -> None:
        """Apply u (4,) (delayed by ``delay_steps`` control periods) for one control period."""
        self.pending.append(np.clip(u, -1.0, 1.0))
        u_now = self.pending.pop(0)
        p = PLANT
        for _ in range(SUBSTEPS):
            w = self.omega
            tau_m = np.clip(p.stall_torque * u_now - self.k_emf * w, -6.0, 6.0)
            drive = tau_m - self.b * w
            moving = w != 0.0
            stuck = ~moving & (np.abs(drive) <= self.coulomb)
            direction = np.where(moving, np.sign(w), np.sign(drive))
            w_new = w + self.h * (drive - self.coulomb * direction) / self.inertia
            w_new = np.where(stuck | (moving & (np.sign(w_new) != np.sign(w))), 0.0, w_new)
            self.theta = self.theta + 0.5 * self.h * (w + w_new)
            self.omega = w_new


def run(controller, commands: np.ndarray, plant: FourWheelPlant, record=None) -> dict:
    """Closed loop over commands (n, 4) rad/s; returns true angles/rates and u, each (n, 4)."""
    n = len(commands)
    theta, rate, u_log, extra = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4)), []
    for k in range(n):
        before = plant.theta.copy()
        u = controller(commands[k], plant.encoder())
        plant.step(u)
        theta[k], rate[k], u_log[k] = plant.theta, (plant.theta - before) / DT, u
        if record is not None:
            extra.append(record(controller))
    return {"theta": theta, "rate": rate, "u": u_log, "extra": np.array(extra)}


def constant(rates, seconds: float) -> np.ndarray:
    return np.tile(np.asarray(rates, dtype=float), (round(seconds / DT), 1))


# --- PID --------------------------------------------------------------------------------------


def test_pid_step_settles_within_2_percent_in_under_a_second():
    target = 4.5  # rad/s = 0.5 m/s
    out = run(PIDController(DT), constant([target] * 4, 3.0), FourWheelPlant())
    err = np.abs(out["rate"] - target) / target
    outside = np.nonzero(np.any(err > 0.02, axis=1))[0]
    settling_time = (outside[-1] + 1) * DT if outside.size else 0.0
    assert settling_time < 1.0, settling_time


def test_pid_tracking_error_bounded_despite_coulomb_friction():
    # A winding-path command that slows to 50 mm/s and reverses: friction flips sign and sticks.
    t = np.arange(0.0, 12.0, DT)
    cmd = 0.9 + 2.0 * np.sin(0.5 * t)
    commands = np.column_stack([cmd, cmd, -cmd, -cmd])
    out = run(PIDController(DT), commands, FourWheelPlant())
    err = np.abs(out["rate"] - commands)[round(1.0 / DT) :]
    assert err.max() < 0.45, err.max()  # 50 mm/s at the rim


def test_pid_integrator_does_not_wind_up_while_saturated():
    plant = FourWheelPlant(coulomb=[50.0, 0.4, 0.4, 0.4])  # lf blocked: above the current limit
    ctrl = PIDController(DT)
    out = run(ctrl, constant([3.0] * 4, 2.0), plant, record=lambda c: c.integral)
    clipped = out["u"][:, 0] >= 1.0
    assert clipped[50:].all()
    held = out["extra"][clipped, 0]
    assert np.ptp(held) == 0.0  # not a single increment while clipped
    assert abs(held[0]) < 0.05
    # The free wheels were never clipped after the start and kept tracking.
    np.testing.assert_allclose(out["rate"][-50:, 1:], 3.0, atol=0.05)


def test_pid_recovers_after_release_without_windup_overshoot():
    plant = FourWheelPlant(coulomb=[50.0, 0.4, 0.4, 0.4])
    ctrl = PIDController(DT)
    run(ctrl, constant([3.0] * 4, 1.0), plant)
    plant.coulomb[0] = 0.4
    out = run(ctrl, constant([3.0] * 4, 4.0), plant)
    # Position form: the wheel catches up its 3 rad of lag, then settles without hunting.
    np.testing.assert_allclose(out["rate"][-100:, 0], 3.0, atol=0.06)
    # The reference leads the last encoder reading by one period of command (module pid).
    assert abs(ctrl.reference_angle[0] - (plant.theta[0] - 3.0 * DT)) < 0.005


def test_pid_uses_only_the_encoders_and_is_deterministic():
    ctrl = PIDController(DT)
    a = run(ctrl, constant([2.0, 2.0, 3.0, 3.0], 1.0), FourWheelPlant())
    ctrl.reset()
    b = run(ctrl, constant([2.0, 2.0, 3.0, 3.0], 1.0), FourWheelPlant())
    np.testing.assert_array_equal(a["u"], b["u"])


def test_controller_output_is_clipped_and_vectorised():
    ctrl = PIDController(DT)
    u = ctrl(np.array([50.0, -50.0, 1.0, 0.0]), np.zeros(4))
    assert u.shape == (4,) and u[0] == 1.0 and u[1] == -1.0 and 0.0 < u[2] < 1.0 and u[3] == 0.0
    with pytest.raises(ValueError, match="shape"):
        ctrl(np.zeros(3), np.zeros(4))


# --- CCC --------------------------------------------------------------------------------------


def _front_back_difference(name: str) -> np.ndarray:
    plant = FourWheelPlant(coulomb=[0.4, 0.4 + 1.5, 0.4, 0.4])  # lb: 1.5 N m more gearbox friction
    out = run(make_controller(name, DT), constant([2.7] * 4, 10.0), plant)  # 300 mm/s
    return out["theta"][:, 0] - out["theta"][:, 1]


def test_ccc_keeps_front_and_back_wheels_closer_than_pid():
    # The stiff wheel lags at the start from rest; both controllers then remove the lag (their
    # wheel integrals), CCC by also holding the partner back. Nominal coupling: about -18 %.
    pid = np.abs(_front_back_difference("pid"))
    ccc = np.abs(_front_back_difference("ccc"))
    assert ccc.max() < 0.9 * pid.max(), (ccc.max(), pid.max())
    assert np.sqrt(np.mean(ccc**2)) < 0.9 * np.sqrt(np.mean(pid**2))
    assert np.all(ccc[-100:] < 1e-3) and np.all(pid[-100:] < 1e-3)


def test_ccc_ratio_weighted_error_bounded_while_steering():
    # Winding path: v = 0.3 m/s, yaw rate 0.6 sin(0.4 t) rad/s (B = 0.4 m), 30 s, one stiff wheel.
    t = np.arange(0.0, 30.0, DT)
    commands = np.array(
        [wheel_rates_from_twist(0.3, 0.6 * math.sin(0.4 * s), 0.111, 0.4) for s in t]
    )
    plant = FourWheelPlant(coulomb=[0.4, 0.4, 1.4, 0.4])
    ctrl = CCCController(DT)
    out = run(
        ctrl, commands, plant, record=lambda c: np.concatenate([c.sync_error, c.coupling_integral])
    )
    eps = np.abs(out["extra"][:, :3])
    third = len(t) // 3
    first, last = eps[:third].mean(axis=0), eps[-third:].mean(axis=0)
    assert np.all(last <= 1.5 * first + 2e-3), (first, last)
    assert eps.max() < 0.1
    assert np.all(np.isfinite(out["extra"])) and np.abs(out["extra"][:, 3:]).max() < 0.1
    assert np.all(out["extra"][:, 5] == 0.0)  # the side loop has no integral: nothing accumulates


def test_ccc_equals_pid_for_equal_commands_without_disturbance():
    commands = np.vstack([constant([3.0] * 4, 2.0), constant([1.0] * 4, 2.0)])
    offsets = np.array([0.0, 0.3, 1.1, 2.0])  # different encoder phases
    pid = run(make_controller("pid", DT), commands, FourWheelPlant(initial_angle=offsets))
    ccc = run(make_controller("ccc", DT), commands, FourWheelPlant(initial_angle=offsets))
    assert np.abs(pid["theta"] - ccc["theta"]).max() < 2e-3
    assert np.abs(pid["u"] - ccc["u"]).max() < 0.01


def test_ccc_sync_error_is_angle_difference_for_equal_commands():
    ctrl = CCCController(DT)
    ctrl(np.full(4, 2.0), np.zeros(4))
    ctrl(np.full(4, 2.0), np.array([0.03, 0.01, 0.02, 0.02]))
    np.testing.assert_allclose(ctrl.sync_error, [0.02, 0.0, 0.0], atol=1e-12)


def test_ccc_corrections_slow_the_leading_wheel():
    ctrl, pid = CCCController(DT), PIDController(DT)
    for c in (ctrl, pid):
        c(np.full(4, 2.0), np.zeros(4))
    theta = np.array([0.05, 0.0, 0.0, 0.0])
    du = ctrl(np.full(4, 2.0), theta) - pid(np.full(4, 2.0), theta)
    assert du[0] < 0.0 < du[1]  # lf leads lb: lf slowed, lb sped up
    assert du[2] > 0.0 and du[3] > 0.0  # and the left side leads: the right side is sped up


# --- tuning -----------------------------------------------------------------------------------


@pytest.mark.parametrize("inertia", [PLANT.free_inertia, PLANT.gripping_inertia])
@pytest.mark.parametrize("loop", ["wheel", "pair", "side"])
@pytest.mark.parametrize("weight", [0.5, 1.0, 2.0])
def test_default_gains_are_stable_with_margin(inertia, loop, weight):
    g = CCCGains()
    terms = {
        "wheel": [(g.wheel, 1.0)],
        "pair": [(g.wheel, 1.0), (g.pair, weight)],
        "side": [(g.wheel, 1.0), (g.side, weight)],
    }[loop]
    assert pole_radius(PLANT, terms, inertia=inertia) <= 0.98
    assert pole_radius(PLANT, terms, inertia=inertia, gain_scale=2.0) < 1.0
    assert gain_margin(PLANT, terms, inertia=inertia) >= 2.0


def test_stability_report_covers_both_inertias():
    rows = stability_report()
    assert {(r.loop, r.inertia) for r in rows} == {
        (loop, j)
        for loop in ("wheel", "pair", "side")
        for j in (PLANT.free_inertia, PLANT.gripping_inertia)
    }
    assert all(r.pole_radius < 1.0 and r.pole_radius_2x < 1.0 for r in rows)


def test_stored_defaults_match_the_design():
    design = design_ccc_gains(PLANT, DT)
    for stored, derived in [
        (PIDGains(), design_pid_gains(PLANT, DT)),
        (CCCGains().wheel, design.wheel),
        (CCCGains().pair, design.pair),
        (CCCGains().side, design.side),
    ]:
        for name in ("kp", "ki", "kd"):
            assert getattr(stored, name) == pytest.approx(getattr(derived, name), rel=1e-3)


def test_design_follows_the_plant():
    heavy = WheelPlant(vehicle_mass=52.0)
    assert design_pid_gains(heavy).kp > design_pid_gains(PLANT).kp


def test_discrete_plant_matches_scipy_zoh():
    j = PLANT.gripping_inertia
    num, den = discrete_plant(PLANT, j, DT)
    k, d = PLANT.stall_torque, PLANT.linear_damping
    ref_num, ref_den, _ = signal.cont2discrete(([k], [j, d, 0.0]), DT, method="zoh")
    np.testing.assert_allclose(num[::-1] / den[-1], np.trim_zeros(ref_num[0], "f"), rtol=1e-9)
    np.testing.assert_allclose(den[::-1] / den[-1], ref_den, rtol=1e-9)


def test_poles_predict_the_controller_on_the_exact_discrete_plant():
    # Run the real PIDController on the exact ZOH model (no friction, no limits, one-step delay) at
    # 2x gain and check the error decays like the predicted slowest pole.
    g = PIDGains()
    doubled = PIDGains(kp=2 * g.kp, ki=2 * g.ki, kd=2 * g.kd)
    j = PLANT.free_inertia
    ss = signal.cont2discrete(
        (np.array([[0.0, 1.0], [0.0, -PLANT.linear_damping / j]]), np.array([[0.0], [1.0 / j]]),
         np.eye(2), np.zeros((2, 1))), DT, method="zoh")  # fmt: skip
    a, b = ss[0], ss[1][:, 0]
    ctrl = PIDController(DT, gains=doubled, plant=WheelPlant(no_load_speed=1e9))
    x, u_prev, errors = np.array([0.0, 0.0]), 0.0, []
    for _ in range(600):
        u = ctrl(np.zeros(4), np.full(4, x[0]))[0] / 1e3  # tiny: never clipped
        x = a @ x + b * PLANT.stall_torque * 1e3 * u_prev  # one-step delay
        u_prev = u
        errors.append(abs(x[0] - ctrl.reference_angle[0]) + abs(x[1]))
        if len(errors) == 1:
            x = x + np.array([0.0, 1.0])  # kick
    radius = pole_radius(PLANT, [(doubled, 1.0)], inertia=j)
    e = np.array(errors)
    observed = (e[300:400].max() / e[100:200].max()) ** (1 / 200)
    assert observed == pytest.approx(radius, abs=0.01)
    assert closed_loop_poles(PLANT, [(doubled, 1.0)], inertia=j).size == 5


# --- interface --------------------------------------------------------------------------------


def test_wheel_rates_from_twist_exact():
    np.testing.assert_array_equal(
        wheel_rates_from_twist(0.5, 0.0, 0.125, 0.5), [4.0, 4.0, 4.0, 4.0]
    )
    np.testing.assert_array_equal(
        wheel_rates_from_twist(0.5, 1.0, 0.125, 0.5), [2.0, 2.0, 6.0, 6.0]
    )
    np.testing.assert_array_equal(
        wheel_rates_from_twist(0.0, -2.0, 0.25, 0.5), [2.0, 2.0, -2.0, -2.0]
    )
    with pytest.raises(ValueError, match="wheel_radius"):
        wheel_rates_from_twist(1.0, 0.0, 0.0, 0.4)


def test_side_rates_are_the_wheel_rates_of_each_side():
    assert side_rates_from_twist(0.5, 1.0, 0.125, 0.5) == (2.0, 6.0)
    rng = np.random.default_rng(3)
    for v, omega in rng.uniform(-2.0, 2.0, (200, 2)).tolist():
        left, right = side_rates_from_twist(v, omega, 0.111, 0.56)
        rates = wheel_rates_from_twist(v, omega, 0.111, 0.56, per_side=3)
        assert rates.tolist() == [left] * 3 + [right] * 3  # the same bits


def test_ackermann_kinematics_gives_ackermann_from_twists_bits():
    xy = np.array([[0.4, 0.3], [0.0, 0.35], [-0.4, 0.3], [0.4, -0.3], [0.0, -0.35], [-0.4, -0.3]])
    kinematics, rates = AckermannKinematics(xy, 0.1), np.zeros(6)
    rng = np.random.default_rng(4)
    twists = [(0.3, 0.0), (0.0, 0.5), (-0.2, 0.1), (0.05, 3.0), *rng.uniform(-1.5, 1.5, (300, 2))]
    folded = 0
    for v, omega in twists:
        expected_rates, expected_angles = ackermann_from_twist(float(v), float(omega), xy, 0.1)
        kinematics(float(v), float(omega), rates)
        assert rates.tobytes() == expected_rates.tobytes()
        assert kinematics.angles.tobytes() == expected_angles.tobytes()
        folded += bool(np.any(rates < 0.0))  # a wheel rolling backwards: its angle was folded
    assert folded > 10


def test_factory_builds_registered_controllers_and_refuses_others():
    assert controller_names() == ("ccc", "p2os", "pid")  # p2os: tests/test_p2os.py
    for name, cls in (("pid", PIDController), ("ccc", CCCController)):
        ctrl = make_controller(name, dt=0.02)
        assert isinstance(ctrl, cls) and isinstance(ctrl, WheelController) and ctrl.dt == 0.02
    assert make_controller("pid", kp=1.5).gains.kp == 1.5
    assert make_controller("ccc", omega_min=0.3).gains.omega_min == 0.3
    with pytest.raises(ValueError, match="ccc, p2os, pid"):
        make_controller("lqr")
    with pytest.raises(ValueError, match="kp"):
        make_controller("pid", kq=1.0)
    with pytest.raises(ValueError, match="dt"):
        make_controller("pid", dt=0.0)


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf])
@pytest.mark.parametrize("field", ["kp", "ki", "kd", "tau_d"])
def test_gains_refuse_negative_and_non_finite(field, bad):
    with pytest.raises(ValueError, match=field):
        PIDGains(**{field: bad})


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_ccc_gains_and_plant_refuse_bad_values(bad):
    with pytest.raises(ValueError, match="omega_min"):
        CCCGains(omega_min=bad)
    with pytest.raises(ValueError, match="rotor_inertia"):
        WheelPlant(rotor_inertia=bad)


def test_derivative_filter_option_keeps_tracking():
    ctrl = PIDController(DT, tau_d=0.01)
    out = run(ctrl, constant([4.5] * 4, 2.0), FourWheelPlant())
    np.testing.assert_allclose(out["rate"][-50:], 4.5, atol=0.09)


def test_controllers_package_never_imports_mujoco_or_rover_sim():
    code = (
        "import sys, controllers, controllers.ccc, controllers.tuning;"
        "roots = {m.split('.')[0] for m in sys.modules};"
        "bad = sorted(roots & {'mujoco', 'rover_sim', 'dm_control'});"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_scalar_pid_path_matches_vector_path():
    """The scalar fast path of PIDController computes what the vectorised path computes."""
    from controllers.pid import PIDController

    rng = np.random.default_rng(7)
    fast, vector = PIDController(0.01), PIDController(0.01)
    assert fast._scalar  # the path the simulator's loop takes
    vector.fast_path = False  # as benchmarks/controller_paths.py switches the twin off
    vector.reset()
    assert not vector._scalar
    theta = np.zeros(4)
    cmd = rng.uniform(-6.0, 6.0, 4)
    for k in range(3000):
        if k % 50 == 0:
            cmd = rng.uniform(-6.0, 6.0, 4)
        theta = theta + rng.normal(0.0, 0.05, 4)  # includes saturation and anti-windup
        np.testing.assert_allclose(fast(cmd, theta), vector(cmd, theta), rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.integral, vector.integral, atol=1e-12)
    np.testing.assert_allclose(fast.reference_angle, vector.reference_angle, atol=1e-12)
    assert fast._lists is not None and vector._lists is None  # each path ran as named


@pytest.mark.parametrize("side_ki", [None, 2.0], ids=["default", "side-integral"])
def test_scalar_ccc_path_matches_vector_path(side_ki):
    """The scalar fast path of CCCController computes what the vectorised path computes,
    through steering (unequal commands), saturation and both anti-windup branches."""
    from dataclasses import replace

    from controllers.ccc import CCCController
    from controllers.tuning import CCCGains

    gains = CCCGains()
    if side_ki is not None:
        gains = replace(gains, side=replace(gains.side, ki=side_ki))
    fast, vector = CCCController(0.01, gains=gains), CCCController(0.01, gains=gains)
    assert fast._scalar
    vector.fast_path = False
    vector.reset()
    assert not vector._scalar
    rng = np.random.default_rng(8)
    plant = FourWheelPlant(coulomb=[0.4, 0.4, 1.4, 0.4])
    clipped = 0
    for k in range(3000):
        if k % 50 == 0:  # steering steps, some beyond what the motors can follow
            cmd = rng.uniform(-8.0, 8.0, 4)
        theta = plant.encoder()
        u = fast(cmd, theta)
        np.testing.assert_allclose(u, vector(cmd, theta), rtol=0, atol=1e-12)
        clipped += bool(np.any(np.abs(u) == 1.0))
        plant.step(u)
    assert 300 < clipped < 2700  # both the free and the saturated branches ran often
    np.testing.assert_allclose(fast.integral, vector.integral, atol=1e-12)
    np.testing.assert_allclose(fast.sync_error, vector.sync_error, atol=1e-12)
    np.testing.assert_allclose(fast.coupling_integral, vector.coupling_integral, atol=1e-12)
