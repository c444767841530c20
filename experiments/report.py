"""The reproduction's report (report.md): the paper's claims checked (``experiments.claims``),
the tables beside the published numbers, the experimenter's calibration with and without, the
mechanism behind the end points, and the figures (``experiments.figures``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controllers import ControllerName
from experiments.claims import check_claims
from experiments.evaluation import CalibrationLevel
from experiments.figures import run_sets, write_figures
from experiments.paper import load_table1, load_table2
from experiments.reproduce import at_level
from odometry import Rule

RULE_LABELS = {Rule.BASELINE: "Baseline", Rule.FEWEST: "Fewest Pulses",
               Rule.ER1: "Expert Rule #1", Rule.ER2: "Expert Rule #2",
               Rule.GYRO_HEADING: "gyro heading (comparison)"}


def _fmt(v: float) -> str:
    return f"{v:+.0f}"


def paper_counterparts(sim: list[dict], paper: list[dict]) -> list[dict | None]:
    """The paper's Table I row beside each simulated row: the n-th simulated run at a path and
    speed pairs with the n-th paper row at that path and speed; None where the paper has none."""
    by_key: dict[tuple[str, float], list[dict]] = {}
    for p in paper:
        by_key.setdefault((p["path"], float(p["speed_mm_s"])), []).append(p)
    seen: dict[tuple[str, float], int] = {}
    out = []
    for r in sim:
        key = (r["path"], float(r["speed_mm_s"]))
        n = seen.get(key, 0)
        seen[key] = n + 1
        rows = by_key.get(key, [])
        out.append(rows[n] if n < len(rows) else None)
    return out


def table1_markdown(data: dict) -> str:
    sim = data["table1"]
    lines = [
        "| path | speed mm/s | Baseline X | Y | ER1 X | Y | ER2 X | Y | gyro-heading X | Y | S |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r, p in zip(sim, paper_counterparts(sim, load_table1()), strict=True):
        cells = [r["path"], f"{r['speed_mm_s']:g}"]
        for rule in ("baseline", "er1", "er2"):
            for axis in ("x", "y"):
                v = _fmt(r[rule][f"{axis}_mm"])
                if p is not None:
                    v += f" ({p[f'{rule}_{axis}_mm']:+.0f})"
                cells.append(v)
        cells += [_fmt(r[Rule.GYRO_HEADING]["x_mm"]), _fmt(r[Rule.GYRO_HEADING]["y_mm"])]
        cells.append(f"{(r['s_left'] + r['s_right']) / 2:.3f}")
        if r["status"] != "stopped":
            cells[0] += f" ({r['status']})"
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table2_markdown(data: dict) -> str:
    paper = load_table2()
    t2 = data["table2"]
    lines = ["| rule | PID (paper) | CCC (paper) |", "|---|---|---|"]
    for rule, label in RULE_LABELS.items():
        cells = [label]
        for c in ControllerName:
            v = f"{t2[c]['rms_mm'][rule]:.0f} mm"
            if rule in paper.get(c, {}):
                v += f" ({paper[c][rule]:.0f} mm)"
            cells.append(v)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def fig7_markdown(data: dict) -> str:
    lines = ["| speed mm/s | controller | S_L | S_R | runs |", "|---|---|---|---|---|"]
    for f in data["fig7"]:
        lines.append(f"| {f['speed_mm_s']:g} | {f['controller']} | {f['s_left']:.3f} | "
                     f"{f['s_right']:.3f} | {f['runs']} |")
    return "\n".join(lines)


LEVEL_LABELS = {CalibrationLevel.NOMINAL: "none (nominal distance per count, firmware track)",
                CalibrationLevel.TRACK: "effective track fitted",
                CalibrationLevel.FULL: "effective track and distance per count fitted"}


def calibration_markdown(data: dict) -> str:
    """The calibration's values, and the claims and Table II at every level."""
    b = data["geometric_track_width_m"]
    lines = ["| controller | level | track width Baseline / ER (m) | distance per count x "
             "Baseline / ER |", "|---|---|---|---|"]
    for c, levels in data["calibration"].items():
        for level, cal in levels.items():
            w, k = cal["track_widths"], cal["distance_scale"]
            lines.append(f"| {c} | {level} | {w['baseline']:.3f} / {w['er1']:.3f} "
                         f"({w['baseline'] / b:.2f} / {w['er1'] / b:.2f} B) | "
                         f"{k['baseline']:.4f} / {k['er1']:.4f} |")
    lines += ["", "| calibration | " + " | ".join(f"claim {c['id']}" for c in data["claims"])
              + " | Table II PID Baseline -> ER2 | CCC |",
              "|---|" + "---|" * (len(data["claims"]) + 2)]
    for level in CalibrationLevel:
        view = at_level(data, level)
        held = check_claims(view)
        t2 = view["table2"]
        mark = " (used above)" if level == data["calibration_level"] else ""
        lines.append(f"| {LEVEL_LABELS[level]}{mark} | "
                     + " | ".join("holds" if c["holds"] else "no" for c in held) + " | "
                     + " | ".join(f"{t2[c]['rms_mm']['baseline']:.0f} -> "
                                  f"{t2[c]['rms_mm']['er2']:.0f} mm" for c in ControllerName)
                     + " |")
    return "\n".join(lines)


def _mean(rows: list[dict], get) -> float:
    values = [get(r) for r in rows]
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(values)) if values else float("nan")


def _heading_at(rows: list[dict], rule: str, metres: float) -> float:
    """Mean |heading error| of ``rule`` where the runs reach ``metres`` along the track, deg."""
    def one(r):
        at = int(np.argmin(np.abs(np.subtract(r["mechanism"]["progress_m"], metres))))
        v = r["mechanism"]["heading_error_deg"][rule][at]
        return None if v is None else abs(v)
    return _mean(rows, one)


def mechanism_markdown(data: dict) -> str:
    """The mechanism in numbers per run set, beside what the paper implies."""
    sets = {title: rows for title, rows in run_sets(data) if rows}
    quantities = [
        ("effectiveness S (mean of sides)", lambda r: (r["s_left"] + r["s_right"]) / 2, "{:.3f}",
         "winding: S about twice the over-count Expert Rule #1 removes (0.14-0.30 for 7-15 %); "
         "CCC lower (Fig. 7)"),
        ("wheels' true over-count (rim - ground travel)", lambda r: 100 * r["over_count"],
         "{:+.1f} %", "winding 7-15 %, straight 0.3-1 % (Table I Baseline Y)"),
        ("intervals: one wheel slips > 10 %, the other < 2 %",
         lambda r: 100 * r["one_slips_other_tracks"], "{:.1f} %",
         "most over-counting intervals (ER1 leaves < 1 % of a 7-15 % over-count)"),
        ("front/back correlation of interval slips", lambda r: r["front_back_slip_correlation"],
         "{:+.2f}", "low or negative (the smaller count is the true one)"),
        ("Expert Rule #1's slip decisions: precision / recall",
         lambda r: (r["er1_precision"], r["er1_recall"]), "{:.2f} / {:.2f}",
         "high: the reading it leaves out is the slipping one"),
        ("Fewest Pulses' slip decisions: precision / recall",
         lambda r: (r["fewest_precision"], r["fewest_recall"]), "{:.2f} / {:.2f}", ""),
    ]
    for rule in ("baseline", "er1", "er2"):
        quantities.append((f"heading error (abs.) at the End Point, {rule}",
                           lambda r, rule=rule: abs(r["mechanism"]["heading_error_end_deg"][rule]),
                           "{:.2f} deg", "about 1 deg or less for ER1/ER2 (X errors of ~100 mm)"
                           if rule != "baseline" else "up to ~5 deg (X errors up to 918 mm)"))
    for metres in (2.5, 5.0, 7.5):
        quantities.append((f"heading error (abs.) of ER1 at {metres:g} m", None, "{:.2f} deg", ""))
    header = "| quantity | " + " | ".join(f"{k} ({len(v)} runs)" for k, v in sets.items())
    lines = [header + " | what the paper implies |", "|---|" + "---|" * (len(sets) + 1)]
    for label, get, fmt, paper in quantities:
        if get is None:
            metres = float(label.split(" at ")[1].split(" m")[0])
            cells = [fmt.format(_heading_at(v, "er1", metres)) for v in sets.values()]
        elif "/" in fmt:  # a pair: precision / recall
            cells = [fmt.format(_mean(v, lambda r, g=get: g(r)[0]), _mean(v, lambda r, g=get:
                                                                          g(r)[1]))
                     for v in sets.values()]
        else:
            cells = [fmt.format(_mean(v, get)) for v in sets.values()]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {paper} |")
    b = data["geometric_track_width_m"]
    level = data["calibration_level"]
    widths = ", ".join(f"{c} {w[level]['track_widths']['baseline']:.3f} m "
                       f"({w[level]['track_widths']['baseline'] / b:.2f} B)"
                       for c, w in data["calibration"].items())
    lines += ["", f"Fitted effective track (Baseline): {widths}; the paper prints none (Mandow et "
              "al. 2007 measured 1.3-1.45 B for a Pioneer 3-AT on hard ground)."]
    return "\n".join(lines)


def findings_markdown(data: dict) -> str:
    """What the simulation shows, why it differs from the paper and what would change it, stated
    with this reproduction's own numbers."""
    by_id = {c["id"]: c for c in data["claims"]}
    rows = [r for r in data["table1"] + data["table2_runs"] if r["path"] == "winding"]
    straight = [r for r in data["table1"] if r["path"] == "straight"]
    one = _mean(rows, lambda r: 100 * r["one_slips_other_tracks"])
    corr = _mean(rows, lambda r: r["front_back_slip_correlation"])
    over = _mean(rows, lambda r: 100 * r["over_count"])
    over_straight = _mean(straight, lambda r: 100 * r["over_count"])
    s = _mean(rows, lambda r: (r["s_left"] + r["s_right"]) / 2)
    y = by_id[1].get("y_rms_mm", {})
    along = (f"RMS of the winding runs' Y errors: Baseline {y.get('baseline', float('nan')):.0f} "
             f"mm, ER1 {y.get('er1', float('nan')):.0f} mm" if y else "no winding runs")
    heading = {k: _mean(rows, lambda r, k=k: abs(r["mechanism"]["heading_error_end_deg"][k]))
               for k in ("baseline", "er1", "er2", "gyro-heading")}
    return f"""\
### What the simulation shows, and why

- **The paper's central effect needs one wheel of a side to slip while the other tracks.** Here
  the wheels over-count by {over:.1f} % of their ground travel on the winding runs and
  {over_straight:.1f} % on the straight ones; in {one:.1f} % of the winding runs' sampling
  intervals one wheel of a side slips by more than 10 % while the other is within 2 % of true
  rolling, and the front and back wheels' interval slips correlate at {corr:+.2f}. Fewest Pulses
  and Expert Rule #1 take about S/2 = {s / 2:.3f} off a side's distance ({along}); what both
  wheels of a side share stays in every encoder rule, and where S/2 exceeds the over-count they
  under-count.
- **Why both wheels of a side slip alike.** The two wheels of a side are tied through the rigid
  chassis (their hubs' ground speed along the side is one and the same) and held to the same rim
  speed by their position loops; on sand the traction of a rigid wheel rises smoothly with slip
  over its whole contact patch (Bekker / Wong-Reece with Janosi or hump shear), so the side's
  traction is shared at equal slip. Front/back count differences then come from the loops'
  transient following errors (S = {s:.3f}), not from one wheel losing grip.
- **Heading.** Encoder heading errs by the difference of the sides' over-counts; it jumps at
  every change of turn direction (the heading-error figure): at the End Point the mean |heading
  error| is {heading['baseline']:.1f} deg for the Baseline, {heading['er1']:.1f} deg for ER1,
  {heading['er2']:.1f} deg for ER2 and {heading['gyro-heading']:.2f} deg with the gyro's
  heading. These lateral errors dominate the winding runs' end points. Expert Rule #2 takes a
  side from the gyro only in the intervals in which exactly one side fails the one-pulse test.
- **What would change it.** Two joint searches (`rover-sim calibrate`;
  `models/pioneer_at/README.md`, "System identification") varied the drive train (the loops,
  the current limit, the motor, the gearbox friction and their spreads), the chassis (mass,
  centre of mass), the tyres' rolling radii, the sand, the layer and a static grip on the floor
  under it (a Stribeck breakaway) inside documented ranges. A yielding drive train (a lower
  current limit, a softer loop) separates the wheels of a side (more intervals in which one
  slips, a lower front/back correlation) but Fewest Pulses then removes more than the
  over-count and Expert Rule #2 fails worse; the floor's breakaway and the spreads of stall
  torque and tyre radius gave no wheel that rolls true while its neighbour spins. The paper's
  pattern needs a traction law in which one wheel of a side grips while the other spins, which
  neither the published sand laws over a contact patch of several cm nor those knobs give.
- **Calibrated inside published ranges, not fitted.** No result is set by hand: encoder counts
  and gyro rates come only from the simulated wheel angles and body rate; the experimenter's
  calibration (effective track, distance per count) is shown with and without above."""


def write_report(data: dict, out: Path, figures: list[str] | None = None) -> None:
    """report.md into ``out``, showing ``figures`` (their file names there, in report order;
    None: every figure drawn here first, ``figures.write_figures``)."""
    figures = write_figures(data, out) if figures is None else figures
    lines = [
        "# Ojeda & Borenstein in simulation",
        "",
        f"`rover-sim reproduce --seed {data['seed']}`"
        + (" --smoke (a reduced run, not the paper's experiment)" if data["smoke"] else "")
        + f": {len(data['table1']) + len(data['table2_runs'])} evaluated runs "
        f"in {data['wall_time_s']:.1f} s on {data['jobs']} worker(s).",
        "",
        "Errors are computed end point minus the simulator's true end point, in the paper's frame "
        "(X lateral, positive to the right of travel; Y along the track), mm. Paper values in "
        f"parentheses. Calibration used: {LEVEL_LABELS[data['calibration_level']]} (the "
        "calibration section shows the others).",
        "",
        "## The paper's claims",
        "",
    ]
    for c in data["claims"]:
        mark = "holds" if c["holds"] else "does NOT hold"
        lines += [f"{c['id']}. **{mark}** — {c['text']}", f"   Simulated: {c['detail']}."]
        if "along_track_holds" in c:
            part = "holds" if c["along_track_holds"] else "does not hold"
            lines += [f"   Along the track (Y) alone it {part}: {c['along_track_detail']}."]
        lines += [""]
    lines += [findings_markdown(data), ""]
    bad = [r["name"] for r in data["table1"] + data["table2_runs"] if r["status"] != "stopped"]
    if bad:
        lines += [f"Runs that did not stop at the End Point (kept in the tables, marked): "
                  f"{', '.join(bad)}.", ""]
    lines += [
        "## Table I: final position error of single runs (PID)", "", table1_markdown(data), "",
        "## Table II: RMS end-point error (\"Mean Square Error\") over the winding runs", "",
        table2_markdown(data), "",
        "With two encoders per side and c = 0.5, Expert Rule #1 equals Fewest Pulses in every "
        "interval (a one-pulse disagreement gives smallest + 0.5 = the mean), so their rows agree.",
        "", "## Figure 7: effectiveness S (Eq. 5-7) on the winding path", "",
        fig7_markdown(data), "",
        "## The experimenter's calibration, with and without", "",
        "One winding run (effective track, against the gyro) and one straight 10 m run (distance "
        "per count, against its measured length) per controller, each on its own sand, at "
        "200 mm/s, as UMBmark calibrates (Borenstein & Feng 1996).", "",
        calibration_markdown(data), "",
        "## The mechanism behind the end points", "",
        mechanism_markdown(data), "",
        "## Figures", "",
    ]
    lines += [f"![{name}]({name})" for name in figures]
    lines += ["", "Every run's files are in `runs/NAME/` (log.csv follows the odometry log "
              "contract; `rover-sim odometry runs/NAME/log.csv --rule er2 ...` re-applies a rule)."]
    (out / "report.md").write_text("\n".join(lines) + "\n")


#: The seeds the track was calibrated on (models/pioneer_at/README.md); any other is held out.
CALIBRATION_SEEDS = (1, 2, 3)


def summary_markdown(per_seed: dict[int, dict]) -> str:
    """Several seeds' reproductions side by side: the claims, Table II and the mechanism."""
    seeds = sorted(per_seed)
    first = per_seed[seeds[0]]
    ids = [c["id"] for c in first["claims"]]
    lines = ["# Ojeda & Borenstein in simulation: several seeds", "",
             f"Seeds {', '.join(map(str, seeds))}; each seed is one robot with its own sand and "
             "noise per run (`seed_S/report.md` has every table and figure). Seeds "
             f"{', '.join(map(str, CALIBRATION_SEEDS))} were used to calibrate the track; the "
             "others are held out. Calibration used: "
             f"{LEVEL_LABELS[first['calibration_level']]}.", "",
             "## The claims per seed", "",
             "| seed | " + " | ".join(f"claim {i}" for i in ids) + " |",
             "|---|" + "---|" * len(ids)]
    for s in seeds:
        kind = "calibration" if s in CALIBRATION_SEEDS else "held out"
        lines.append(f"| {s} ({kind}) | " + " | ".join(
            "holds" if c["holds"] else "no" for c in per_seed[s]["claims"]) + " |")
    held_out = [s for s in seeds if s not in CALIBRATION_SEEDS]
    if held_out:
        counts = [sum(per_seed[s]["claims"][k]["holds"] for s in held_out)
                  for k in range(len(ids))]
        lines.append("| held out: holds on | " + " | ".join(
            f"{n}/{len(held_out)}" for n in counts) + " |")
    for c in first["claims"]:
        lines += ["", f"{c['id']}. {c['text']}"]
    paper = load_table2()
    lines += ["", "## Table II per seed (RMS end-point error, mm; paper in the header)", "",
              f"| seed | PID Baseline ({paper['pid']['baseline']:.0f}) | PID ER2 "
              f"({paper['pid']['er2']:.0f}) | CCC Baseline ({paper['ccc']['baseline']:.0f}) | "
              f"CCC ER2 ({paper['ccc']['er2']:.0f}) | winding S PID / CCC | one slips, other "
              "tracks | front/back slip correlation |", "|---|---|---|---|---|---|---|---|"]
    for s in seeds:
        d = per_seed[s]
        t2 = d["table2"]
        wind = [r for r in d["table1"] + d["table2_runs"] if r["path"] == "winding"]
        s_of = {c: _mean([r for r in wind if r["controller"] == c],
                         lambda r: (r["s_left"] + r["s_right"]) / 2) for c in ("pid", "ccc")}
        lines.append(f"| {s} | {t2['pid']['rms_mm']['baseline']:.0f} | "
                     f"{t2['pid']['rms_mm']['er2']:.0f} | {t2['ccc']['rms_mm']['baseline']:.0f} | "
                     f"{t2['ccc']['rms_mm']['er2']:.0f} | {s_of['pid']:.3f} / {s_of['ccc']:.3f} | "
                     f"{_mean(wind, lambda r: 100 * r['one_slips_other_tracks']):.1f} % | "
                     f"{_mean(wind, lambda r: r['front_back_slip_correlation']):+.2f} |")
    return "\n".join(lines) + "\n"


def robots_markdown(cases: dict[str, dict]) -> str:
    """Several robots' reproductions side by side (``ROBOT`` or ``ROBOT/seed_S`` each): whether
    the paper's conclusions transfer, claim by claim, with the numbers behind them."""
    keys = list(cases)
    first = cases[keys[0]]
    lines = ["# Ojeda & Borenstein on several robots", "",
             "Each column is one robot's reproduction of the paper's experiment set (its files "
             "in the column's folder). Robots slower than the paper's runs are driven at their "
             "top speed there. Calibration used: "
             f"{LEVEL_LABELS[first['calibration_level']]}.", "",
             "## The claims", "", "| claim | " + " | ".join(
                 f"{k} (seed {cases[k]['seed']})" for k in keys) + " |",
             "|---|" + "---|" * len(keys)]
    for i, claim in enumerate(first["claims"]):
        cells = []
        for k in keys:
            c = cases[k]["claims"][i]
            cells.append(("holds" if c["holds"] else "no") + f": {c['detail']}")
        lines.append(f"| {claim['id']}. {claim['text']} | " + " | ".join(cells) + " |")
    lines += ["", "## The mechanism", "", "| quantity (winding runs) | " + " | ".join(keys) + " |",
              "|---|" + "---|" * len(keys)]
    quantities = [
        ("S, mean of sides", lambda r: (r["s_left"] + r["s_right"]) / 2, "{:.3f}"),
        ("wheels' true over-count", lambda r: 100 * r["over_count"], "{:+.1f} %"),
        ("one wheel slips > 10 %, another < 2 %", lambda r: 100 * r["one_slips_other_tracks"],
         "{:.1f} %"),
        ("front/back slip correlation", lambda r: r["front_back_slip_correlation"], "{:+.2f}"),
        ("Expert Rule #1 slip decisions: precision", lambda r: r["er1_precision"], "{:.2f}"),
        ("Expert Rule #1 slip decisions: recall", lambda r: r["er1_recall"], "{:.2f}"),
        ("Fewest Pulses slip decisions: precision", lambda r: r["fewest_precision"], "{:.2f}"),
        ("Fewest Pulses slip decisions: recall", lambda r: r["fewest_recall"], "{:.2f}"),
    ]
    for label, get, fmt in quantities:
        cells = []
        for k in keys:
            rows = [r for r in cases[k]["table1"] + cases[k]["table2_runs"]
                    if r["path"] == "winding"]
            cells.append(fmt.format(_mean(rows, get)))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
