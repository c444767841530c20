"""The common interface of the wheel controllers, their registry, and twist-to-wheel kinematics.

Every controller runs at a fixed control period ``dt`` and, each step, maps the driver's commanded
wheel rates and the encoder angles to a normalized motor voltage::

    u = controller(commanded_rate, measured_angle)   # (n,) rad/s, (n,) rad -> (n,) in [-1, 1]

for the n driven wheels of the robot, the left ones first (front to back), then the right ones:
n = 4 for the Pioneer AT, in the order :data:`WHEEL_NAMES` = ("lf", "lb", "rf", "rb"); n = 6
for the six-wheeled rocker-bogie (``rover_sim.robots`` names each robot's wheels). Controllers
are registered by name (as dm_control's ``suite``) and built with :func:`make_controller`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import StrEnum
from typing import Any, Protocol, runtime_checkable

import numpy as np

from checks import number

WHEEL_NAMES: tuple[str, str, str, str] = ("lf", "lb", "rf", "rb")


class ControllerName(StrEnum):
    """The built-in controllers, by the names the command line and configs use."""

    PID = "pid"  # independent per-wheel PID, the paper's conventional controller (Sec. 3.1)
    CCC = "ccc"  # cross-coupled control (Sec. 2.2)

N_WHEELS = 4
LEFT: tuple[int, int] = (0, 1)
RIGHT: tuple[int, int] = (2, 3)


@runtime_checkable
class WheelController(Protocol):
    """A rate controller of n wheels (left ones first, then the right ones) with internal
    state.

    Attributes:
        dt: control period (s); the controller must be called exactly once per period.
    """

    dt: float

    def reset(self) -> None:
        """Clear the state; the next call starts afresh from the measured angles."""

    def __call__(self, commanded_rate: Any, measured_angle: Any) -> np.ndarray:
        """One control step.

        Args:
            commanded_rate: (n,) wheel rates from the driver (rad/s, positive = forward).
            measured_angle: (n,) encoder wheel angles (rad), count * 2 pi / CPR.

        Returns:
            (n,) normalized motor voltage (PWM duty) in [-1, 1].
        """
        ...


_REGISTRY: dict[str, Callable[..., WheelController]] = {}


def register(name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Class decorator: make a controller constructor available to :func:`make_controller`."""

    def add(factory: Callable[..., Any]) -> Callable[..., Any]:
        if name in _REGISTRY:  # a ControllerName is a str: both spellings are the same key
            raise ValueError(f"controller {name!r} is already registered")
        _REGISTRY[name] = factory
        return factory

    return add


def controller_names() -> tuple[str, ...]:
    """Names accepted by :func:`make_controller`, sorted."""
    _load_builtin()
    return tuple(sorted(_REGISTRY))


def make_controller(name: str, dt: float = 0.01, **gains: Any) -> WheelController:
    """Build a registered controller.

    Args:
        name: "pid" (:class:`controllers.pid.PIDController`) or "ccc"
            (:class:`controllers.ccc.CCCController`).
        dt: control period (s).
        **gains: passed to the constructor: ``gains=`` a whole gains dataclass, ``plant=`` a
            :class:`controllers.plant.WheelPlant`, or single gain fields (e.g. ``kp=1.0`` for
            "pid"; ``pair=PIDGains(...)`` or ``omega_min=0.2`` for "ccc").

    Raises:
        ValueError: unknown name (the message lists the choices) or unknown gain.
    """
    _load_builtin()
    if name not in _REGISTRY:
        raise ValueError(f"unknown controller {name!r}; choices: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name](dt, **gains)


def wheel_rates_from_twist(
    v: float, omega: float, wheel_radius: float, track_width: float, per_side: int = 2
) -> np.ndarray:
    """Skid-steer inverse kinematics: body twist to the wheel rates.

    w_L = (v - omega B / 2) / r for every left wheel, w_R = (v + omega B / 2) / r for every right
    one.

    Args:
        v: forward speed (m/s).
        omega: yaw rate (rad/s, positive = counter-clockwise, i.e. turning left).
        wheel_radius: r (m).
        track_width: B, distance between the left and right wheel centres (m).
        per_side: wheels a side (2 for the Pioneer, in :data:`WHEEL_NAMES` order).

    Returns:
        (2 per_side,) wheel rates (rad/s), the left wheels first.
    """
    if not (0.0 < wheel_radius < math.inf and 0.0 < track_width < math.inf):  # one test per call
        for label, x in (("wheel_radius", wheel_radius), ("track_width", track_width)):
            number(x, label, low=0.0, low_open=True, unit="m")
    left, right = side_rates_from_twist(v, omega, wheel_radius, track_width)
    if per_side == 2:
        return np.array([left, left, right, right], dtype=float)
    return np.repeat(np.array([left, right], dtype=float), per_side)


def side_rates_from_twist(v: float, omega: float, wheel_radius: float,
                          track_width: float) -> tuple[float, float]:
    """:func:`wheel_rates_from_twist`'s two rates as floats, (w_L, w_R) rad/s, unchecked: the
    control loop's call (its caller checks r and B once)."""
    return (v - omega * track_width / 2.0) / wheel_radius, (
        v + omega * track_width / 2.0) / wheel_radius


class AckermannKinematics:
    """:func:`ackermann_from_twist` for one robot, the control loop's call: the same operations
    on the same values (the same bits), the arithmetic on floats and only the angle functions
    in numpy.

    ``kinematics(v, omega, rates)`` writes the wheel rates (rad/s) into ``rates`` (n,) and the
    steering angles (rad) into :attr:`angles` (n,).
    """

    def __init__(self, wheel_xy: np.ndarray, wheel_radius: float) -> None:
        xy = np.asarray(wheel_xy, dtype=float)
        self._x, self._y = xy[:, 0].tolist(), xy[:, 1].tolist()
        self.wheel_radius = wheel_radius
        n = len(xy)
        self.angles = np.zeros(n)
        self._vx, self._vy = np.zeros(n), np.zeros(n)

    def __call__(self, v: float, omega: float, rates: np.ndarray) -> None:
        vx = [v - omega * y for y in self._y]
        vy = [omega * x for x in self._x]
        self._vx[:], self._vy[:] = vx, vy
        delta = np.arctan2(self._vy, self._vx, out=self.angles)
        for d in delta.tolist():
            if not -math.pi / 2 <= d <= math.pi / 2:  # fold (NaN too: the fold keeps it)
                np.subtract(delta, math.pi, out=delta, where=delta > math.pi / 2)
                np.add(delta, math.pi, out=delta, where=delta < -math.pi / 2)
                break
        r = self.wheel_radius
        rates[:] = [(a * c + b * s) / r for a, b, c, s in zip(
            vx, vy, np.cos(delta).tolist(), np.sin(delta).tolist(), strict=True)]


def ackermann_from_twist(v: float, omega: float, wheel_xy: np.ndarray,
                         wheel_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Steered-wheel inverse kinematics: every wheel rolls about one instantaneous centre.

    A body twist (v along x, omega about z, at the body frame's origin) moves the wheel contact
    point (x, y) at (v - omega y, omega x). Each wheel is steered along that velocity,
    delta = atan2(omega x, v - omega y) folded into [-pi/2, pi/2] (a wheel rolls backwards
    rather than turning past its side), and turns at the speed along its heading:
    w = ((v - omega y) cos delta + omega x sin delta) / r.

    Args:
        v, omega: the twist (m/s, rad/s counter-clockwise).
        wheel_xy: (n, 2) wheel positions in the body frame, m.
        wheel_radius: r (m).

    Returns:
        (rates (n,) rad/s, steering angles (n,) rad, counter-clockwise from straight ahead).
    """
    xy = np.asarray(wheel_xy, dtype=float)
    vx = v - omega * xy[:, 1]
    vy = omega * xy[:, 0]
    delta = np.arctan2(vy, vx)
    delta = np.where(delta > math.pi / 2, delta - math.pi, delta)
    delta = np.where(delta < -math.pi / 2, delta + math.pi, delta)
    rates = (vx * np.cos(delta) + vy * np.sin(delta)) / wheel_radius
    return rates, delta


def _load_builtin() -> None:
    # The built-in controllers register themselves on import.
    from . import ccc, pid  # noqa: F401
