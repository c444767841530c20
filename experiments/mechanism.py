"""How a run's odometry errors arise: the wheels' true slip per sampling interval and what the
rules make of it (the mechanism, not just the end points).

Everything here is computed from a run's ``log``, ``truth`` and ``info`` (``rover_sim.runner``),
never from the simulator's internals, so it applies to any recorded run.

True slip of a wheel over one sampling interval. On a rigid chassis the longitudinal ground
velocity of a hub on side y is v_x - omega y, the same for the front and the back wheel of a side
(the x offset of a hub does not enter). So over an interval the ground travel of side L is
d_L = (delta p . heading) - delta(yaw) B / 2 (and + for side R), and a wheel's slip is

    s = (r delta(angle) - d) / max(|r delta(angle)|, |d|)

the interval form of the paper's slip (> 0: the wheel turned more than it travelled, an
over-count; < 0 skid, fewer pulses; Footnote 7). Intervals in which a side moves less than
``MIN_TRAVEL_M`` are left out (standing, or turning on the spot).
"""

from __future__ import annotations

import numpy as np

from odometry import Rule, apply_rule

#: Rules whose side displacements do not depend on the track width or the gyro.
_B_FREE = {Rule.BASELINE, Rule.FEWEST, Rule.ER1}
#: A side that moves less than this in an interval has no meaningful slip ratio (m).
MIN_TRAVEL_M = 5e-4
#: "One wheel of a side slips while the other rolls nearly true": > 10 % and < 2 % slip.
SLIPPING, TRACKING = 0.10, 0.02


def sides_of(wheels) -> dict[str, tuple[str, ...]]:
    """{"left": the wheels named l..., "right": r...}, front to back as given (the log contract:
    an encoder's name starts with its side's letter)."""
    wheels = list(wheels)
    return {"left": tuple(w for w in wheels if w.startswith("l")),
            "right": tuple(w for w in wheels if w.startswith("r"))}


def wheels_of(truth: dict[str, np.ndarray]) -> tuple[str, ...]:
    """The wheels a truth table has angles of, in its column order."""
    return tuple(k[len("angle_"):] for k in truth if k.startswith("angle_"))


def side_ground_travel(truth: dict[str, np.ndarray], track_width_m: float) -> dict[str, np.ndarray]:
    """Longitudinal ground travel of each side's hubs over every interval, m: {side: (M,)}."""
    dx, dy = np.diff(truth["x"]), np.diff(truth["y"])
    yaw = truth["yaw"]
    mid = 0.5 * (yaw[1:] + yaw[:-1])
    along = dx * np.cos(mid) + dy * np.sin(mid)  # start frame: x forward, y left
    turn = np.diff(yaw) * track_width_m / 2.0
    return {"left": along - turn, "right": along + turn}


def interval_slip(truth: dict[str, np.ndarray], info: dict) -> dict[str, np.ndarray]:
    """True slip of every wheel over every interval, {wheel: (M,)}, NaN where its side barely
    moved (see the module doc)."""
    r = float(info["wheel_radius_m"])
    ground = side_ground_travel(truth, float(info["track_width_m"]))
    out = {}
    for side, wheels in sides_of(wheels_of(truth)).items():
        d = ground[side]
        for w in wheels:
            rim = r * np.diff(truth[f"angle_{w}"])
            scale = np.maximum(np.abs(rim), np.abs(d))
            s = np.divide(rim - d, scale, out=np.full_like(d, np.nan), where=scale > 0)
            s[np.abs(d) < MIN_TRAVEL_M] = np.nan
            out[w] = s
    return out


def one_slips_other_tracks(slips: dict[str, np.ndarray]) -> dict[str, float]:
    """Per side, the fraction of (moving) intervals in which one wheel slips by more than
    ``SLIPPING`` while another is within ``TRACKING`` of true rolling."""
    out = {}
    for side, wheels in sides_of(slips).items():
        a = np.abs(np.stack([slips[w] for w in wheels]))
        ok = np.isfinite(a).all(axis=0)
        a = np.where(np.isfinite(a), a, 0.0)
        hit = (a.max(axis=0) > SLIPPING) & (a.min(axis=0) < TRACKING)
        out[side] = float(hit[ok].mean()) if ok.any() else float("nan")
    return out


def front_back_correlation(slips: dict[str, np.ndarray]) -> dict[str, float]:
    """Per side, the correlation of the front and the back wheel's interval slips."""
    out = {}
    for side, wheels in sides_of(slips).items():
        f, b = slips[wheels[0]], slips[wheels[-1]]
        ok = np.isfinite(f) & np.isfinite(b)
        if ok.sum() < 3 or np.std(f[ok]) == 0 or np.std(b[ok]) == 0:
            out[side] = float("nan")
        else:
            out[side] = float(np.corrcoef(f[ok], b[ok])[0, 1])
    return out


def heading_errors(log_increments: dict[str, np.ndarray],
                   truth: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each path's heading minus the true yaw at every log row, rad: {name: (M + 1,)}; the
    paths are ``rule_paths``' (M + 1, 3) arrays."""
    return {name: path[:, 2] - truth["yaw"] for name, path in log_increments.items()}


def over_count(elog, truth: dict[str, np.ndarray], scales: dict[str, float],
               paths: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Cumulative counted minus true travelled distance along the run, m, {rule: (M + 1,)}, for
    every rule in ``paths``: its centre's distance, |D_L + D_R| / 2 per interval at the metres per
    count ``scales[rule]`` (from the path's own steps for the rules whose D depends on B)."""
    true = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(truth["x"]), np.diff(truth["y"])))))
    out = {}
    for rule in paths:
        inc = apply_rule(rule, elog, scales[rule], 1.0) if rule in _B_FREE else None
        if inc is None:  # rules whose distance depends on B: from the path's own steps
            steps = np.hypot(np.diff(paths[rule][:, 0]), np.diff(paths[rule][:, 1]))
        else:
            steps = np.abs(0.5 * (inc.d_left + inc.d_right))
        out[str(rule)] = np.concatenate(([0.0], np.cumsum(steps))) - true
    return out


def slip_by_turn_rate(slips: dict[str, np.ndarray], truth: dict[str, np.ndarray],
                      edges_rad_s: np.ndarray) -> dict[str, np.ndarray]:
    """Mean slip of the inner and outer wheels of a turn per bin of |yaw rate| (rad/s): {"inner",
    "outer": (len(edges) - 1,)} averaged over front and back, NaN for an empty bin."""
    rate = np.diff(truth["yaw"]) / np.diff(truth["t"])
    left, right = (_side_mean(slips, wheels) for wheels in sides_of(slips).values())
    outer = np.where(rate >= 0, right, left)  # turning left (+yaw): the right side is outside
    inner = np.where(rate >= 0, left, right)
    which = np.digitize(np.abs(rate), edges_rad_s) - 1
    out = {}
    for name, values in (("inner", inner), ("outer", outer)):
        means = np.full(len(edges_rad_s) - 1, np.nan)
        for k in range(len(means)):
            sel = (which == k) & np.isfinite(values)
            if sel.any():
                means[k] = values[sel].mean()
        out[name] = means
    return out


#: Points of the profiles along the path that results.json keeps per run.
PROFILE_POINTS = 26
#: Bins of |yaw rate| for slip against turn rate, rad/s.
TURN_RATE_EDGES = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.45, 0.7)


def progress(truth: dict[str, np.ndarray]) -> np.ndarray:
    """Progress along the track at every log row, m (the start frame's x, the paper's Y)."""
    return np.asarray(truth["x"], dtype=float)


def along_path(values: np.ndarray, where: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``values`` (per log row) at the rows where progress ``where`` first reaches each of
    ``points`` (m); NaN past the run's end."""
    reached = np.maximum.accumulate(where)
    idx = np.searchsorted(reached, points, side="left")
    out = np.full(len(points), np.nan)
    ok = idx < len(values)
    out[ok] = values[idx[ok]]
    return out


def profile(elog, truth: dict[str, np.ndarray], info: dict, paths: dict[str, np.ndarray],
            scales: dict[str, float]) -> dict:
    """One run's mechanism in numbers, as results.json keeps it (lists, JSON-ready).

    ``paths``: every rule's dead-reckoned path (``experiments.evaluation.rule_paths``) under the
    run's calibration; ``scales``: each rule's metres per count under it.

    - ``one_slips_other_tracks``, ``front_back_slip_correlation``: per side;
    - ``mean_slip``: per wheel, the mean of its interval slips;
    - ``heading_error_end_deg``: every rule's heading minus the true yaw at the end;
    - ``progress_m`` and, at those points along the track, ``heading_error_deg`` and
      ``over_count_mm`` (counted minus true distance, per rule);
    - ``slip_by_turn_rate``: the inner and outer wheels' mean slip per bin of |yaw rate|."""
    slips = interval_slip(truth, info)
    heading = heading_errors(paths, truth)
    where = progress(truth)
    points = np.linspace(0.0, 10.0, PROFILE_POINTS)
    counted = over_count(elog, truth, scales, paths)
    by_rate = slip_by_turn_rate(slips, truth, np.asarray(TURN_RATE_EDGES))
    return {
        "one_slips_other_tracks": one_slips_other_tracks(slips),
        "front_back_slip_correlation": front_back_correlation(slips),
        "mean_slip": {w: _finite_mean(v) for w, v in slips.items()},
        "heading_error_end_deg": {k: float(np.degrees(v[-1])) for k, v in heading.items()},
        "progress_m": points.tolist(),
        "heading_error_deg": {k: _listed(np.degrees(along_path(v, where, points)))
                              for k, v in heading.items()},
        "over_count_mm": {k: _listed(1000 * along_path(v, where, points))
                          for k, v in counted.items()},
        "slip_by_turn_rate": {"edges_rad_s": list(TURN_RATE_EDGES),
                              **{k: _listed(v) for k, v in by_rate.items()}},
    }


def _side_mean(slips: dict[str, np.ndarray], wheels: tuple[str, ...]) -> np.ndarray:
    """Per interval, the mean slip of a side's wheels that have one (NaN where none has)."""
    stack = np.stack([slips[w] for w in wheels])
    ok = np.isfinite(stack)
    n = ok.sum(axis=0)
    total = np.where(ok, stack, 0.0).sum(axis=0)
    return np.divide(total, n, out=np.full(stack.shape[1], np.nan), where=n > 0)


def _finite_mean(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def _listed(v: np.ndarray) -> list:
    """A JSON-ready list: NaN as None."""
    return [None if not np.isfinite(x) else float(x) for x in v]
