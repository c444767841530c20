"""The stand-in for the paper's radio-control operator (pure Python/numpy, no MuJoCo).

Ojeda & Borenstein, Section 3: "we directed the robot manually toward the End Point using radio
control ... With the human-operated radio control we managed consistently to stop the robot within
a circle of 2 cm radius around the exact End Point."

:class:`Driver` sees the *true* pose (as the operator did) and commands a body speed v (m/s) and yaw
rate omega (rad/s):

* steering: pure pursuit on the path, lookahead clip(L0 + k_L v, L_min, L_max) with v the current
  speed command; past the path's end the path is continued straight along its end heading, so
  the final approach lines up with the End Point;
* speed: the commanded speed, reached through an acceleration ramp, and cut near the end by
  v = min(speed, sqrt(2 a_brake d), k_d d), never below a creep speed, where d is the remaining
  distance to the End Point projected on the path's end heading (in the last ``end_zone_m`` of
  arc length) or the remaining arc length (before). The loop is closed on the true pose, so a
  robot whose wheels slip on the sand, or which lags its command, still stops at the End Point;
* stopping: once d <= ``stop_tolerance_m`` (or d < 0: the robot overshot; it is never reversed)
  the command is latched to zero; ``done`` turns True when the pose has been still for
  ``settle_time_s`` (or, if it never comes to rest, after ``settle_timeout_s``). A run longer
  than ``timeout_factor`` x the nominal time ends with ``timed_out``; a robot more than
  ``max_path_error_m`` off the path ends the run as ``lost``.

Two operators (``DriverConfig.mode``): ``"follower"`` (:class:`Driver`, the smooth law above,
the default) and ``"joystick"`` (:class:`Joystick`): a human on the radio control's two sticks,
who wants what the follower's law would command but moves the sticks in steps, only when what
they see passes a dead band, and a reaction time after seeing it (the intermittent corrections
of the human operator: Craik 1947, Br. J. Psychol. 38:56-61; the perceive-decide-act cycle of
Card, Moran & Newell 1983, *The Psychology of Human-Computer Interaction*, 240 ms, range
105-470 ms). :func:`make_driver` builds the one a config names.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from checks import check_fields, number
from rover_sim.paths import Path

#: Commanded-speed range, m/s: 50-1500 mm/s, the speeds of the paper's Table I.
MIN_SPEED_M_S = 0.05
MAX_SPEED_M_S = 1.5


class DriverState(enum.Enum):
    """Phase of a run."""

    DRIVING = "driving"  # following the path (including the final braking)
    SETTLING = "settling"  # command latched to zero, waiting for the robot to be still
    DONE = "done"  # stopped at the End Point
    TIMED_OUT = "timed_out"  # gave up: the run took longer than the timeout
    LOST = "lost"  # gave up: the robot is farther than max_path_error_m from the path


_ENDED = frozenset((DriverState.DONE, DriverState.TIMED_OUT, DriverState.LOST))
# The two states a run goes on in (identity tests: cheaper than hashing an Enum member).
_DRIVING, _SETTLING = DriverState.DRIVING, DriverState.SETTLING


class DriverMode(enum.StrEnum):
    """Who drives: the smooth path follower or a human's joystick."""

    FOLLOWER = "follower"
    JOYSTICK = "joystick"


#: The reaction times accepted, s: the Model Human Processor's range of the perceive-decide-act
#: cycle (Card, Moran & Newell 1983: 105-470 ms), rounded out to 0.1-0.5 s.
REACTION_TIME_S = (0.1, 0.5)


@dataclass(frozen=True)
class DriverConfig:
    """Operator parameters (our choices, tuned in tests/test_driver.py; the paper gives none).

    Attributes:
        lookahead_min_m: shortest pure-pursuit lookahead, m. 0.3 m.
        lookahead_max_m: longest lookahead, m. 0.5 m (~the robot's length; longer cuts the
            winding path's 0.76 m-radius turns by more than a few cm).
        lookahead_base_m: L0 of the speed-scaled lookahead L0 + k_L v, m. 0.3 m.
        lookahead_time_s: k_L, s. 0.15 s: 0.31 m at 0.05 m/s, 0.39 m at 0.6 m/s, 0.5 m at 1.5 m/s.
            The speed is the current command, so the lookahead shortens during the final braking
            and the last lateral error is taken out over a shorter distance.
        accel_m_s2: ramp of the commanded speed at the start (and after any dip), m/s^2. 0.5.
        brake_decel_m_s2: a_brake of the sqrt(2 a_brake d) braking profile, m/s^2. 0.4.
        approach_gain_per_s: k_d of the final k_d d approach, 1/s. 1.0 (a 1-s time constant).
        creep_speed_m_s: smallest forward command before the stop, m/s. 0.01 (10 mm/s).
        stop_tolerance_m: stop once the remaining distance is below this, m. 0.005.
        end_zone_m: remaining arc length below which d is measured on the end heading, m. 1.0.
        still_speed_m_s: the robot counts as still below this speed (from pose differences), m/s.
            0.002.
        still_yaw_rate_rad_s: ... and below this yaw rate, rad/s. 0.01.
        settle_time_s: time still, after the stop command, before ``done``, s. 0.3.
        settle_timeout_s: ``done`` this long after the stop command even if the pose never
            comes to rest (contact jitter), s; :attr:`Driver.settled` is then False. 3.
        timeout_factor: the run times out after this many nominal times. 4.
        timeout_margin_s: added to the timeout, s. 5 (slack for short, fast runs).
        max_path_error_m: give up (state LOST) when the robot is this far from the path, m. 0.75:
            on the 2 m track, a robot 0.75 m off the straight path has a wheel at the sand's edge;
            the operator would have stopped it.
        mode: a :class:`DriverMode`: "follower" (the smooth law, default) or "joystick" (a
            human's sticks; :class:`Joystick`). The joystick's parameters:
        reaction_time_s: the mean time from seeing an error to the stick's move, s. 0.25: the
            perceive-decide-act cycle of the Model Human Processor, 240 ms (Card, Moran & Newell
            1983; simple visual reaction times are 0.2-0.25 s); 0.1-0.5 accepted (its range).
        reaction_time_sd_s: the standard deviation of each correction's reaction time, s (drawn
            from the run's seed, clipped to the accepted range). 0.05: ~20 % of the mean, the
            spread of simple reaction times (our reading, L); 0-0.2.
        dead_band_m: the operator corrects the steering when the aim point (the follower's
            pure-pursuit goal) is this far beside the arc the held stick steers, m. 0.03: our
            choice (L), a few cm seen over the lookahead's 0.3-0.5 m; 0.005-0.2.
        steer_step_rad_s: the steering stick's positions are whole multiples of this yaw rate,
            rad/s. 0.05: our choice (L), the winding path's turns at 200 mm/s need ~5 steps;
            0.01-0.5.
        speed_steps: the throttle's positions below the cruise speed: multiples of cruise /
            speed_steps (and the creep speed for the last centimetres). 4: our choice (L); 1-20.
        preview_time_s: the operator looks at least this far ahead in time: the aim point is
            max(the follower's lookahead, preview_time_s v) ahead, s. 1.0: human drivers' preview
            of about 1 s (0.5-2 s; MacAdam 1981, "Application of an optimal preview control for
            simulation of closed-loop automobile driving"); with 0.25 s of reaction the pursuit
            then stays stable at the Pioneer's 1.5 m/s (0.5 m ahead, it weaves off the track
            there: its loop frequency about sqrt(2) v / L against the delay); 0-3.
    """

    lookahead_min_m: float = 0.3
    lookahead_max_m: float = 0.5
    lookahead_base_m: float = 0.3
    lookahead_time_s: float = 0.15
    accel_m_s2: float = 0.5
    brake_decel_m_s2: float = 0.4
    approach_gain_per_s: float = 1.0
    creep_speed_m_s: float = 0.01
    stop_tolerance_m: float = 0.005
    end_zone_m: float = 1.0
    still_speed_m_s: float = 0.002
    still_yaw_rate_rad_s: float = 0.01
    settle_time_s: float = 0.3
    settle_timeout_s: float = 3.0
    timeout_factor: float = 4.0
    timeout_margin_s: float = 5.0
    max_path_error_m: float = 0.75
    mode: str = DriverMode.FOLLOWER
    reaction_time_s: float = 0.25
    reaction_time_sd_s: float = 0.05
    dead_band_m: float = 0.03
    steer_step_rad_s: float = 0.05
    speed_steps: int = 4
    preview_time_s: float = 1.0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", DriverMode(self.mode))
        except ValueError:
            raise ValueError(f"unknown driver mode {self.mode!r}; choose from "
                             f"{', '.join(map(str, DriverMode))}") from None
        number(self.reaction_time_s, "reaction_time_s", low=REACTION_TIME_S[0],
               high=REACTION_TIME_S[1], unit="s")
        number(self.reaction_time_sd_s, "reaction_time_sd_s", low=0.0, high=0.2, unit="s")
        number(self.dead_band_m, "dead_band_m", low=0.005, high=0.2, unit="m")
        number(self.steer_step_rad_s, "steer_step_rad_s", low=0.01, high=0.5, unit="rad/s")
        number(self.preview_time_s, "preview_time_s", low=0.0, high=3.0, unit="s")
        if isinstance(self.speed_steps, bool) or not isinstance(self.speed_steps, int) or not (
                1 <= self.speed_steps <= 20):
            raise ValueError(f"speed_steps must be a whole number in [1, 20], got "
                             f"{self.speed_steps!r}")
        self._check_follower()

    def _check_follower(self) -> None:
        positive = (
            "lookahead_min_m",
            "lookahead_max_m",
            "accel_m_s2",
            "brake_decel_m_s2",
            "approach_gain_per_s",
            "creep_speed_m_s",
            "stop_tolerance_m",
            "end_zone_m",
            "still_speed_m_s",
            "still_yaw_rate_rad_s",
            "max_path_error_m",
        )
        non_negative = (
            "lookahead_base_m",
            "lookahead_time_s",
            "settle_time_s",
            "settle_timeout_s",
            "timeout_margin_s",
        )
        check_fields(self, positive=positive, non_negative=non_negative)
        if self.lookahead_max_m < self.lookahead_min_m:
            raise ValueError(
                f"lookahead_max_m ({self.lookahead_max_m}) must be >= lookahead_min_m "
                f"({self.lookahead_min_m})"
            )
        if self.settle_timeout_s < self.settle_time_s:
            raise ValueError(
                f"settle_timeout_s ({self.settle_timeout_s}) must be >= settle_time_s "
                f"({self.settle_time_s})"
            )
        number(self.timeout_factor, "timeout_factor", low=1.0)


class Driver:
    """Closed-loop operator driving the robot along ``path`` to its End Point.

    Args:
        path: the reference path (see :mod:`rover_sim.paths`); its last point is the End Point.
        speed_m_s: commanded cruise speed, m/s, in [0.05, 1.5] (ValueError otherwise).
        config: operator parameters.

    Attributes:
        state: the run's :class:`DriverState`.
        overshot: True if the robot passed the End Point (before or after the stop command).
        settled: True if the robot came to rest after the stop (False if the run ended by
            ``settle_timeout_s`` or by timeout).
        nominal_time_s: length / speed plus the ramps' extra time, s.
        timeout_s: timeout_factor * nominal_time_s + timeout_margin_s, s.
    """

    def __init__(self, path: Path, speed_m_s: float, config: DriverConfig | None = None) -> None:
        if not isinstance(path, Path):
            raise ValueError(f"path must be a rover_sim.paths.Path, got {type(path).__name__}")
        number(speed_m_s, "speed_m_s", low=MIN_SPEED_M_S, high=MAX_SPEED_M_S, unit="m/s")
        self.path = path
        self.speed_m_s = float(speed_m_s)
        self.config = c = config if config is not None else DriverConfig()
        v = self.speed_m_s
        self.nominal_time_s = (
            path.length_m / v + v / (2.0 * c.accel_m_s2) + v / (2.0 * c.brake_decel_m_s2)
        )
        self.timeout_s = c.timeout_factor * self.nominal_time_s + c.timeout_margin_s
        self.state = DriverState.DRIVING
        self.overshot = False
        self.settled = False
        self._stop_time = 0.0
        ex, ey = path.end_point
        self._end = (ex, ey)
        self._end_dir = (math.cos(path.end_heading), math.sin(path.end_heading))
        # The control loop's constants as plain attributes (one look-up each per decision).
        self._point_at = path.point_at_float
        self._closest_from = path.closest_from
        self._stop_tolerance = c.stop_tolerance_m
        self._two_brake = 2.0 * c.brake_decel_m_s2
        self._approach_gain, self._creep, self._accel = (
            c.approach_gain_per_s, c.creep_speed_m_s, c.accel_m_s2)
        self._lookahead_law = (c.lookahead_base_m, c.lookahead_time_s, c.lookahead_min_m,
                               c.lookahead_max_m)
        self._length = path.length_m
        self._zone_start = path.length_m - c.end_zone_m
        self._hint: int | None = None
        self._xs = path.points[:, 0].tolist()
        self._ys = path.points[:, 1].tolist()
        self._max_err2 = c.max_path_error_m**2
        self._t0: float | None = None
        self._t_prev = 0.0
        self._v_prev = 0.0
        self._pose_prev = (0.0, 0.0, 0.0)
        self._still_since: float | None = None
        self._aim = (0.0, 0.0)  # the pure-pursuit goal's lateral offset (m) and distance^2 (m^2)

    @property
    def timed_out(self) -> bool:
        """True if the run ended by timeout."""
        return self.state is DriverState.TIMED_OUT

    @property
    def lost(self) -> bool:
        """True if the run was abandoned because the robot left the path."""
        return self.state is DriverState.LOST

    @property
    def done(self) -> bool:
        """True once the run has ended (at the End Point, by timeout, or lost)."""
        return self.state in _ENDED

    def command(self, x: float, y: float, yaw: float, t: float) -> tuple[float, float, bool]:
        """Speed command for the true pose at time t.

        Args:
            x, y: true position, m. yaw: true heading, rad. t: simulation time, s (non-decreasing).

        Returns:
            (v, omega, done): forward speed, m/s (>= 0); yaw rate, rad/s (CCW +); True once the run
            has ended (then v = omega = 0; see :attr:`state`, :attr:`timed_out`, :attr:`lost`).
        """
        if self._t0 is None:
            self._t0 = self._t_prev = t
            self._pose_prev = (x, y, yaw)
        state = self.state
        if state is not _DRIVING and state is not _SETTLING:  # ended
            return 0.0, 0.0, True
        if t - self._t0 > self.timeout_s:
            self.state = DriverState.TIMED_OUT
            return 0.0, 0.0, True
        # Locate: the arc length s of the closest path point and the remaining distance d,
        # measured on the end heading in the last ``end_zone_m`` (< 0: overshot), else as the
        # remaining arc length; lost farther than ``max_path_error_m`` from the path.
        hint = self._hint
        if hint is None:
            s, i = self.path.closest_arc_length((x, y))
        else:
            s, i = self._closest_from(x, y, hint)
        self._hint = i
        ex, ey = self._xs[i] - x, self._ys[i] - y  # to the closest vertex (within 5 mm of the path)
        if ex * ex + ey * ey > self._max_err2:
            self.state = DriverState.LOST
            return 0.0, 0.0, True
        if s >= self._zone_start:
            ex, ey = self._end
            d = (ex - x) * self._end_dir[0] + (ey - y) * self._end_dir[1]
        else:
            d = self._length - s
        if state is _SETTLING:
            return self._settle(x, y, yaw, t, d)
        if d <= self._stop_tolerance:
            return self._stop(x, y, yaw, t, d)
        return self._drive(x, y, yaw, t, s, d)

    def _settle(self, x: float, y: float, yaw: float, t: float,
                d: float) -> tuple[float, float, bool]:
        """SETTLING: the command is zero; done once still for ``settle_time_s`` (or after
        ``settle_timeout_s``)."""
        c = self.config
        if d < 0.0:  # coasted past the End Point after the stop command
            self.overshot = True
        dt = t - self._t_prev
        px, py, pyaw = self._pose_prev
        self._pose_prev = (x, y, yaw)
        self._t_prev = t
        if dt > 0.0:
            dyaw = (yaw - pyaw + math.pi) % (2.0 * math.pi) - math.pi
            dx, dy = x - px, y - py
            moving = (  # sqrt of the sum, not math.hypot: the compiled operator's arithmetic
                math.sqrt(dx * dx + dy * dy) > c.still_speed_m_s * dt
                or abs(dyaw) > c.still_yaw_rate_rad_s * dt
            )
            if moving:
                self._still_since = t
        if t - self._still_since >= c.settle_time_s:
            self.state = DriverState.DONE
            self.settled = True
            return 0.0, 0.0, True
        if t - self._stop_time >= c.settle_timeout_s:
            self.state = DriverState.DONE
            return 0.0, 0.0, True
        return 0.0, 0.0, False

    def _stop(self, x: float, y: float, yaw: float, t: float,
              d: float) -> tuple[float, float, bool]:
        """The End Point is reached (or passed): latch the command to zero and start settling."""
        self.overshot = d < 0.0
        self.state = DriverState.SETTLING
        self._still_since = t
        self._stop_time = t
        self._pose_prev = (x, y, yaw)
        self._t_prev = t
        self._v_prev = 0.0
        return 0.0, 0.0, False

    def _drive(self, x: float, y: float, yaw: float, t: float, s: float,
               d: float) -> tuple[float, float, bool]:
        """DRIVING: the speed law, then pure pursuit on the (extended) path.

        Speed: cruise, the braking profile sqrt(2 a_brake d), the final approach k_d d, the creep
        floor; then the start ramp v_prev + a dt (m/s). Steering: pure pursuit towards the point
        one lookahead ahead on the path, continued straight along its end heading (rad/s)."""
        v = self.speed_m_s
        v_brake = math.sqrt(self._two_brake * d)
        if v_brake < v:
            v = v_brake
        v_approach = self._approach_gain * d
        if v_approach < v:
            v = v_approach
        if v < self._creep:
            v = self._creep
        v_ramp = self._v_prev + self._accel * (t - self._t_prev)
        if v_ramp < v:
            v = v_ramp
        s_goal = s + self._lookahead(v)
        if s_goal <= self._length:
            gx, gy = self._point_at(s_goal)
        else:
            extra = s_goal - self._length
            gx = self._end[0] + extra * self._end_dir[0]
            gy = self._end[1] + extra * self._end_dir[1]
        dx, dy = gx - x, gy - y
        cy, sy = math.cos(yaw), math.sin(yaw)
        lateral = -sy * dx + cy * dy  # goal's offset to the left in the robot frame, m
        dist2 = dx * dx + dy * dy
        self._aim = (lateral, dist2)
        self._v_prev = v
        self._t_prev = t
        return v, 2.0 * lateral / dist2 * v if dist2 > 1e-12 else 0.0, False

    def _lookahead(self, v: float) -> float:
        """The pure-pursuit lookahead at speed ``v``, m: clip(L0 + k_L v, L_min, L_max)."""
        base, per_speed, low, high = self._lookahead_law
        lookahead = base + per_speed * v
        if lookahead < low:
            return low
        if lookahead > high:
            return high
        return lookahead


class Joystick(Driver):
    """A human on the radio control's sticks (``DriverConfig.mode = "joystick"``).

    Each operator update the follower's law (:class:`Driver`, on the true pose, as the operator
    sees it) says what the operator wants, (v_d, omega_d). The sticks hold their positions
    until what the operator sees passes a dead band:

    * steering: the aim point is more than ``dead_band_m`` beside the arc the held yaw rate
      steers (its lateral offset less omega_held d^2 / (2 v_d), d its distance);
    * throttle: v_d's step differs from the held one (steps of cruise / ``speed_steps``; the
      creep speed below the first step; 0 once the follower stops).

    Then, a reaction time later (``reaction_time_s`` + N(0, ``reaction_time_sd_s``) from
    ``rng``, clipped to 0.1-0.5 s; the operator makes no other correction meanwhile), both sticks
    move to the steps of what was wanted when the error was seen: omega_d rounded to a whole
    multiple of ``steer_step_rad_s``, v_d's step. The run ends when the follower's does.

    Args: as :class:`Driver`, and ``rng``: the generator of the reaction times (the run's seed).

    Attributes:
        corrections: the stick moves made, (time seen s, time moved s, v m/s, omega rad/s).
    """

    def __init__(self, path: Path, speed_m_s: float, config: DriverConfig | None = None, *,
                 rng: np.random.Generator) -> None:
        super().__init__(path, speed_m_s, config)
        self.rng = rng
        self._preview_time = self.config.preview_time_s
        self._speed_steps, self._dead_band = self.config.speed_steps, self.config.dead_band_m
        self.stick = (0.0, 0.0)  # the held (v, omega)
        self._pending: tuple[float, float, float, float] | None = None  # seen, move, v, omega
        self.corrections: list[tuple[float, float, float, float]] = []

    def command(self, x: float, y: float, yaw: float, t: float) -> tuple[float, float, bool]:
        v_d, omega_d, done = Driver.command(self, x, y, yaw, t)
        if done:
            self.stick = (0.0, 0.0)
            return 0.0, 0.0, True
        if self._pending is not None and t >= self._pending[1] - 1e-9:
            self.stick = self._pending[2:]
            self.corrections.append(self._pending)
            self._pending = None
        if self._pending is None and self._sees_error(v_d):
            reaction = self.config.reaction_time_s + self.config.reaction_time_sd_s * float(
                self.rng.standard_normal())
            reaction = min(max(reaction, REACTION_TIME_S[0]), REACTION_TIME_S[1])
            self._pending = (t, t + reaction, self._throttle(v_d), self._steering(omega_d))
        return self.stick[0], self.stick[1], False

    def _lookahead(self, v: float) -> float:
        """The follower's lookahead, or the operator's preview (``preview_time_s`` v) if
        longer, m."""
        follower, preview = Driver._lookahead(self, v), self._preview_time * v
        return preview if preview > follower else follower  # max(follower, preview)

    def _throttle(self, v_d: float) -> float:
        """The throttle's step for the wanted speed, m/s: 0, the creep speed, or a whole
        multiple of cruise / speed_steps (the nearest; never above the cruise speed)."""
        if v_d <= 0.0:
            return 0.0
        steps, creep = self._speed_steps, self._creep
        step = self.speed_m_s / steps
        level = min(math.floor(v_d / step + 0.5), steps) * step
        return level if level >= creep else creep

    def _steering(self, omega_d: float) -> float:
        """The steering stick's step nearest the wanted yaw rate, rad/s."""
        step = self.config.steer_step_rad_s
        return math.floor(omega_d / step + 0.5) * step

    def _sees_error(self, v_d: float) -> bool:
        """The throttle's step has changed, or the aim point is beyond the dead band."""
        if self._throttle(v_d) != self.stick[0]:
            return True
        if v_d <= 0.0 or self.state is not _DRIVING:
            return False
        lateral, dist2 = self._aim
        held = self.stick[1] * dist2 / (2.0 * v_d)  # where the held yaw rate's arc passes, m
        return abs(lateral - held) > self._dead_band


def make_driver(path: Path, speed_m_s: float, config: DriverConfig | None = None, *,
                rng: np.random.Generator | None = None) -> Driver:
    """The operator ``config.mode`` names: a :class:`Driver` or a :class:`Joystick` (which
    needs ``rng``, the run's generator of its reaction times)."""
    config = config if config is not None else DriverConfig()
    if config.mode == DriverMode.JOYSTICK:
        if rng is None:
            raise ValueError("the joystick operator needs a random generator (rng)")
        return Joystick(path, speed_m_s, config, rng=rng)
    return Driver(path, speed_m_s, config)
