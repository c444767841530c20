"""The paper's two reference trajectories on the 12 m x 2 m sand track (pure numpy).

Ojeda & Borenstein, Section 3: the robot was driven by radio control from the Start Point to the
End Point 10 m away, "along two different trajectories. One was a straight path and the other a
winding path roughly similar to the one shown in Figure 6. Following the trajectory of the winding
path results in a total travel distance of ~11.2 m."

Frame (ours, not the paper's): the start pose is the origin, x forward along the track, y to the
left, yaw counter-clockwise from +x. The End Point is (10, 0) m. The track is centred on y = 0.
(The paper's result frame has Y along the track and X lateral; that conversion belongs to the
reporting code.)

A :class:`Path` is a dense polyline (one vertex every ~1 cm of arc length) with its cumulative arc
length, and cheap scalar look-ups (:meth:`Path.closest_arc_length`, :meth:`Path.point_at`,
:meth:`Path.heading_at`) meant for a 100 Hz Python control loop.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cache

import numpy as np

#: End Point in our frame, m: 10 m straight ahead of the Start Point (paper, Section 3).
END_POINT_M = (10.0, 0.0)
#: Travel distance of the winding path, m (paper, Section 3: "~11.2 m").
WINDING_LENGTH_M = 11.2
#: Vertex spacing of the stored polylines, m.
VERTEX_SPACING_M = 0.01

# Winding-path shape (our choice; Figure 6 is only described as "winding"):
#   y(x) = A sin(phi(x)) for 0 <= x <= 10 m - R, then a straight run-out of R = 1 m to the End
#   Point; phi(0) = 0, phi(10 - R) = n pi, phi'(x) proportional to a window that ramps smoothly
#   (cubic smoothstep) from 0 to 1 over the first and last WINDING_RAMP_M metres of the winding
#   part.
# phi' = 0 at both ends of the winding part gives zero slope and zero curvature there, so the path
# joins the start heading and the run-out smoothly; all lobes have the same height A, which makes
# the best use of the track width. n = 4 half-waves give three centre-line crossings ("a few
# crossings", Figure 6). The straight run-out is the operator lining up on the End Point, which the
# paper's 2 cm stopping accuracy needs. A is solved so that the length is 11.2 m: A ~ 0.535 m, max
# heading ~ 40 deg, smallest curvature radius ~ 0.76 m (>= 0.6 m, so a skid-steer can follow it at
# 600 mm/s); the robot (~0.5 m wide) keeps > 0.2 m from the edges of the 2 m track.
WINDING_HALF_WAVES = 4
WINDING_RAMP_M = 1.0
WINDING_RUN_OUT_M = 1.0
#: Largest allowed lateral excursion of the winding path, m (2 m track, ~0.5 m wide robot).
WINDING_MAX_ABS_Y_M = 0.70
_FINE_STEP_M = 0.001  # construction grid for the winding path, m


@dataclass(frozen=True, eq=False)
class Path:
    """A planar reference path as a dense polyline.

    Attributes:
        name: registry name ("straight", "winding").
        points: (n, 2) vertices [x, y], m, n >= 2, consecutive vertices distinct. Stored read-only.
        arc_length: (n,) cumulative chord length at each vertex, m; arc_length[0] == 0.
        headings: (n,) tangent direction at each vertex, rad, unwrapped (continuous).
    """

    name: str
    points: np.ndarray
    arc_length: np.ndarray = field(init=False, repr=False)
    headings: np.ndarray = field(init=False, repr=False)
    # Python-list copies for the scalar fast paths (list indexing is ~10x faster than numpy's).
    _xs: list[float] = field(init=False, repr=False)
    _ys: list[float] = field(init=False, repr=False)
    _s: list[float] = field(init=False, repr=False)
    _h: list[float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        pts = np.array(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise ValueError(f"points must have shape (n >= 2, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points must be finite")
        seg = np.hypot(*np.diff(pts, axis=0).T)
        if np.any(seg <= 0.0):
            raise ValueError("points must not repeat: consecutive vertices must be distinct")
        s = np.concatenate(([0.0], np.cumsum(seg)))
        d = np.gradient(pts, s, axis=0)
        h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        for arr in (pts, s, h):
            arr.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "arc_length", s)
        object.__setattr__(self, "headings", h)
        object.__setattr__(self, "_xs", pts[:, 0].tolist())
        object.__setattr__(self, "_ys", pts[:, 1].tolist())
        object.__setattr__(self, "_s", s.tolist())
        object.__setattr__(self, "_h", h.tolist())

    @property
    def length_m(self) -> float:
        """Total arc length, m."""
        return self._s[-1]

    @property
    def end_point(self) -> tuple[float, float]:
        """Last vertex (x, y), m."""
        return (self._xs[-1], self._ys[-1])

    @property
    def end_heading(self) -> float:
        """Tangent direction at the end, rad."""
        return self._h[-1]

    def closest_arc_length(
        self, xy: tuple[float, float], hint: int | None = None
    ) -> tuple[float, int]:
        """Arc length of the point of the path closest to ``xy``.

        With ``hint`` (the index returned by the previous call) this is a local hill-climb from that
        vertex, O(distance moved / vertex spacing): ~2 us per call in a 100 Hz loop. It finds the
        *local* minimum of the distance, which is the right one while the query point stays within
        a curvature radius of the path. Without a hint it searches all vertices (vectorised).

        Args:
            xy: query point (x, y), m.
            hint: vertex index to start from, or None for a global search.

        Returns:
            (s, index): s in [0, length_m] m, projected onto the adjacent segment; index of the
            closest vertex, to pass back as the next ``hint``.
        """
        px, py = float(xy[0]), float(xy[1])
        if hint is None:
            pts = self.points
            i = int(np.argmin((pts[:, 0] - px) ** 2 + (pts[:, 1] - py) ** 2))
            return self._project(px, py, i), i
        return self.closest_from(px, py, int(hint))

    def closest_from(self, px: float, py: float, hint: int) -> tuple[float, int]:
        """:meth:`closest_arc_length` of the point (px, py) (floats, m) from vertex ``hint``
        (an int): the control loop's call, without the argument conversions."""
        xs, ys = self._xs, self._ys
        last = len(xs) - 1
        i = start = hint if 0 <= hint <= last else min(max(hint, 0), last)
        ex, ey = xs[i] - px, ys[i] - py
        d = ex * ex + ey * ey  # x * x: ** 2 is the C library's pow, not always x * x
        while i < last:
            ex, ey = xs[i + 1] - px, ys[i + 1] - py
            dn = ex * ex + ey * ey
            if dn >= d:
                break
            i += 1
            d = dn
        if i == start:  # (moved ahead, the vertex behind is farther: the climb came from it)
            while i > 0:
                ex, ey = xs[i - 1] - px, ys[i - 1] - py
                dn = ex * ex + ey * ey
                if dn >= d:
                    break
                i -= 1
                d = dn
        return self._project(px, py, i), i

    def _project(self, px: float, py: float, i: int) -> float:
        """Arc length of (px, py) projected onto the segment ahead of / behind vertex i,
        whichever the point lies beside."""
        xs, ys, s = self._xs, self._ys, self._s
        if i < len(xs) - 1:
            ex, ey = xs[i + 1] - xs[i], ys[i + 1] - ys[i]
            t = ((px - xs[i]) * ex + (py - ys[i]) * ey) / (ex * ex + ey * ey)
            if t > 0.0:
                return s[i] + min(t, 1.0) * (s[i + 1] - s[i])
        if i > 0:
            ex, ey = xs[i] - xs[i - 1], ys[i] - ys[i - 1]
            t = ((px - xs[i - 1]) * ex + (py - ys[i - 1]) * ey) / (ex * ex + ey * ey)
            if t < 1.0:
                return s[i - 1] + max(t, 0.0) * (s[i] - s[i - 1])
        return s[i]

    def _segment(self, s: float) -> tuple[int, float]:
        """Segment index j and fraction f in [0, 1] of arc length s (clipped to the path)."""
        sl = self._s
        j = bisect_right(sl, s) - 1
        if j < 0:
            return 0, 0.0
        if j >= len(sl) - 1:
            return len(sl) - 2, 1.0
        return j, (s - sl[j]) / (sl[j + 1] - sl[j])

    def point_at(self, s: float | np.ndarray) -> tuple[float, float] | np.ndarray:
        """Point at arc length ``s`` (m), linear between vertices, clipped to [0, length_m].

        A scalar gives an (x, y) tuple (fast path); an array of shape (k,) gives a (k, 2) array.
        """
        if isinstance(s, (float, int)) or np.ndim(s) == 0:
            return self.point_at_float(float(s))
        sa = np.asarray(s, dtype=float)
        return np.stack(
            [
                np.interp(sa, self.arc_length, self.points[:, 0]),
                np.interp(sa, self.arc_length, self.points[:, 1]),
            ],
            axis=-1,
        )

    def point_at_float(self, s: float) -> tuple[float, float]:
        """:meth:`point_at` of a float ``s``: the control loop's call, one function deep."""
        sl = self._s
        j = bisect_right(sl, s) - 1
        xs, ys = self._xs, self._ys
        if j < 0:
            j, f = 0, 0.0
        elif j >= len(sl) - 1:
            j, f = len(sl) - 2, 1.0
        else:
            f = (s - sl[j]) / (sl[j + 1] - sl[j])
        return (xs[j] + f * (xs[j + 1] - xs[j]), ys[j] + f * (ys[j + 1] - ys[j]))

    def heading_at(self, s: float | np.ndarray) -> float | np.ndarray:
        """Tangent direction (rad, wrapped to [-pi, pi)) at arc length ``s`` (m), clipped.

        Interpolated linearly between the vertex headings. Scalar in, float out; array in, array
        out.
        """
        if isinstance(s, (float, int)) or np.ndim(s) == 0:
            j, f = self._segment(float(s))
            h = self._h[j] + f * (self._h[j + 1] - self._h[j])
            return (h + math.pi) % (2.0 * math.pi) - math.pi
        h = np.interp(np.asarray(s, dtype=float), self.arc_length, self.headings)
        return (h + np.pi) % (2.0 * np.pi) - np.pi


def _resample_uniform(xy: np.ndarray, spacing: float) -> np.ndarray:
    """Resample a fine polyline (m, 2) at uniform arc-length steps of about ``spacing`` m."""
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    n = int(math.ceil(s[-1] / spacing)) + 1
    su = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(su, s, xy[:, 0]), np.interp(su, s, xy[:, 1])], axis=1)


def straight_path() -> Path:
    """The paper's straight path: (0, 0) -> (10, 0) m, vertices every 1 cm."""
    n = int(round(END_POINT_M[0] / VERTEX_SPACING_M)) + 1
    x = np.linspace(0.0, END_POINT_M[0], n)
    return Path("straight", np.stack([x, np.zeros_like(x)], axis=1))


def winding_profile(
    x: np.ndarray,
    amplitude_m: float,
    *,
    progress_m: float = END_POINT_M[0],
    half_waves: int = WINDING_HALF_WAVES,
    ramp_m: float = WINDING_RAMP_M,
    run_out_m: float = WINDING_RUN_OUT_M,
) -> np.ndarray:
    """Lateral offset y(x) of the winding path, m (see the module constants).

    Args:
        x: (m,) increasing abscissae from 0 to ``progress_m``, m; dense (the phase is integrated
            with the trapezoid rule on this grid).
        amplitude_m: lobe height A, m.

    Returns:
        (m,) y = A sin(phi(x)) on the winding part, exactly 0 on the straight run-out.
    """
    end = progress_m - run_out_m
    u0 = np.clip(x / ramp_m, 0.0, 1.0)
    u1 = np.clip((end - x) / ramp_m, 0.0, 1.0)
    window = u0 * u0 * (3.0 - 2.0 * u0) * u1 * u1 * (3.0 - 2.0 * u1)
    phi = np.concatenate(([0.0], np.cumsum(0.5 * (window[1:] + window[:-1]) * np.diff(x))))
    phi *= half_waves * math.pi / phi[-1]
    return np.where(x < end, amplitude_m * np.sin(phi), 0.0)


def winding_path(length_m: float = WINDING_LENGTH_M) -> Path:
    """The winding path: a smooth zig-zag from (0, 0) to (10, 0) m of the given length.

    Heading 0 and curvature 0 at both ends; the lobe height is solved (Brent) so that the polyline
    length equals ``length_m``. Raises ValueError if that needs |y| > WINDING_MAX_ABS_Y_M.
    """
    progress = END_POINT_M[0]
    if not length_m > progress:
        raise ValueError(f"length_m must exceed the 10 m progress, got {length_m}")
    x = np.linspace(0.0, progress, int(round(progress / _FINE_STEP_M)) + 1)
    unit = winding_profile(x, 1.0)

    def excess(amplitude: float) -> float:
        return float(np.sum(np.hypot(np.diff(x), amplitude * np.diff(unit)))) - length_m

    if excess(WINDING_MAX_ABS_Y_M) < 0.0:
        raise ValueError(
            f"length_m={length_m} needs a lateral excursion above {WINDING_MAX_ABS_Y_M} m"
        )
    amplitude = brent_root(excess, 0.0, WINDING_MAX_ABS_Y_M, xtol=1e-12)
    fine = np.stack([x, amplitude * unit], axis=1)
    return Path("winding", _resample_uniform(fine, VERTEX_SPACING_M))


#: brent_root's default relative tolerance: four machine epsilons (scipy.optimize.brentq's).
BRENT_RTOL = 4.0 * 2.220446049250313e-16


def brent_root(f: Callable[[float], float], a: float, b: float, *, xtol: float,
               rtol: float = BRENT_RTOL, maxiter: int = 100) -> float:
    """A root of ``f`` in [a, b] (f(a), f(b) of opposite signs, else ValueError) by Brent's
    method (R. P. Brent, Algorithms for Minimization without Derivatives, 1973, ch. 4): inverse
    quadratic extrapolation or secant steps while they shrink the bracket fast enough, else
    bisection, to within xtol + rtol |x|. Step for step the variant of
    ``scipy.optimize.brentq`` (its iterates, so its root, bit for bit; a test holds them
    equal), without importing scipy.optimize (0.4-0.5 s in every worker process)."""
    x_prev, x_cur = float(a), float(b)
    f_prev, f_cur = f(x_prev), f(x_cur)
    if f_prev * f_cur > 0.0:
        raise ValueError("brent_root: f(a) and f(b) must have opposite signs")
    if f_prev == 0.0:
        return x_prev
    if f_cur == 0.0:
        return x_cur
    x_blk = f_blk = s_prev = s_cur = 0.0
    for _ in range(maxiter):
        if f_prev != 0.0 and f_cur != 0.0 and (
                math.copysign(1.0, f_prev) != math.copysign(1.0, f_cur)):
            x_blk, f_blk = x_prev, f_prev  # the bracket's other end
            s_prev = s_cur = x_cur - x_prev
        if abs(f_blk) < abs(f_cur):  # keep the best estimate in x_cur
            x_prev, x_cur, x_blk = x_cur, x_blk, x_cur
            f_prev, f_cur, f_blk = f_cur, f_blk, f_cur
        delta = (xtol + rtol * abs(x_cur)) / 2
        s_bis = (x_blk - x_cur) / 2
        if f_cur == 0.0 or abs(s_bis) < delta:
            return x_cur
        s_prev, s_cur = _brent_step(x_prev, x_cur, x_blk, f_prev, f_cur, f_blk, s_prev,
                                    s_cur, s_bis, delta)
        x_prev, f_prev = x_cur, f_cur
        x_cur += s_cur if abs(s_cur) > delta else (delta if s_bis > 0 else -delta)
        f_cur = f(x_cur)
    raise ValueError(f"brent_root: no convergence in {maxiter} iterations")


def _brent_step(x_prev: float, x_cur: float, x_blk: float, f_prev: float, f_cur: float,
                f_blk: float, s_prev: float, s_cur: float, s_bis: float,
                delta: float) -> tuple[float, float]:
    """brent_root's next (previous step, step): the interpolated step if short enough, else
    the bisection."""
    if abs(s_prev) > delta and abs(f_cur) < abs(f_prev):
        if x_prev == x_blk:  # secant
            s_try = -f_cur * (x_cur - x_prev) / (f_cur - f_prev)
        else:  # inverse quadratic
            d_prev = (f_prev - f_cur) / (x_prev - x_cur)
            d_blk = (f_blk - f_cur) / (x_blk - x_cur)
            s_try = -f_cur * (f_blk * d_blk - f_prev * d_prev) / (d_blk * d_prev
                                                                  * (f_blk - f_prev))
        bound = 3 * abs(s_bis) - delta
        if 2 * abs(s_try) < (abs(s_prev) if abs(s_prev) < bound else bound):
            return s_cur, s_try
    return s_bis, s_bis


class PathName(StrEnum):
    """The paper's two trajectories (Section 3), by the names the command line and configs use."""

    STRAIGHT = "straight"
    WINDING = "winding"


#: Registry of the paper's trajectories: name -> factory.
PATHS: dict[PathName, Callable[[], Path]] = {
    PathName.STRAIGHT: straight_path,
    PathName.WINDING: winding_path,
}


def make_path(name: str) -> Path:
    """The registered path called ``name`` (built once, then cached; Paths are immutable).

    Raises ValueError for an unknown name, listing the choices.
    """
    if not isinstance(name, str) or name not in PATHS:
        raise ValueError(f"unknown path {name!r}; choose one of: {', '.join(PATHS)}")
    return _build_path(name)


@cache
def _build_path(name: str) -> Path:
    return PATHS[name]()
