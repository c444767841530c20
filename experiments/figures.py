"""The reproduction's figures (matplotlib, PNG), each a function of results.json's content:
the paper's Figures 7-10 simulated, and the mechanism behind them (heading error and over-count
along the path, slip against turn rate, how often one wheel of a side slips while the other
tracks)."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from experiments.paper import load_table1

CONTROLLERS = (("pid", "*"), ("ccc", "o"))
RULES = (("baseline", "Baseline"), ("er1", "Expert Rule #1"), ("er2", "Expert Rule #2"),
         ("gyro-heading", "gyro heading"))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _tight_layout(fig, **kwargs) -> None:
    """``fig.tight_layout(**kwargs)``, leaving the figure without a layout engine: tight_layout
    leaves a placeholder one, for which savefig first lays the figure out by a whole draw of
    its own (matplotlib's ``print_figure``), which that engine does not use: the same pixels
    without it, at 0.87 of the figures' CPU time. (With an autolayout of the rcParams, which
    would lay the figure out anew, the placeholder stays.)"""
    import matplotlib

    fig.tight_layout(**kwargs)
    if not (matplotlib.rcParams["figure.autolayout"]
            or matplotlib.rcParams["figure.constrained_layout.use"]):
        fig.set_layout_engine(None)


def _save(fig, out: Path, name: str, names: list[str]) -> None:
    _tight_layout(fig)
    fig.savefig(out / name, dpi=120)
    _pyplot().close(fig)
    names.append(name)


def write_figures(data: dict, out: Path, figures: Sequence[str] | None = None) -> list[str]:
    """The ``figures`` (names in ``FIGURES``; None: every one) into ``out``; returns their file
    names in report order."""
    names: list[str] = []
    for name in FIGURES:
        if figures is None or name in figures:
            FIGURES[name](data, out, names)
    return names


def warm_up(payload: dict) -> dict:
    """Worker (``experiments.engine.Task``): pay a figure worker's first costs ahead of its
    figures (matplotlib's import, its fonts and first draw: ~0.9 s), on a worker that would
    otherwise sit idle (``reproduce.run_all``: one that has no run left); {} or {"error": why},
    never an exception. The figures drawn after it are the same."""
    import io

    try:
        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot([0, 1], [0, 1], marker="o", label="warm-up")
        ax.set_title("warm-up")
        ax.legend()
        _tight_layout(fig)
        fig.savefig(io.BytesIO(), format="png", dpi=120)
        plt.close(fig)
    except Exception as exc:  # the figures themselves will say what is wrong
        return {"error": f"{type(exc).__name__}: {exc}"}
    return {}


def figures_task(payload: dict) -> dict:
    """Worker (``experiments.engine.Task``): the figures ``payload["figures"]`` of
    ``payload["data"]`` into ``payload["out"]``; {"files": {figure: its files}} or {"error":
    why}, never an exception."""
    out = Path(payload["out"])
    try:
        return {"files": {name: write_figures(payload["data"], out, [name])
                          for name in payload["figures"]}}
    except Exception as exc:  # reported by the parent, never a worker crash
        return {"error": f"{type(exc).__name__}: {exc}"}


def draw_figures(cases: dict[str, tuple[dict, Path]], executor=None) -> dict[str, list[str]]:
    """Every figure of each case, {key: (results.json's content, directory)}, into its
    directory: on ``executor``'s workers (``experiments.executors``), each case's shared out
    among them (``figure_groups``), or here one after the other (None). Returns {key: the
    figures' file names in report order}. Interrupted: ``KeyboardInterrupt``."""
    from experiments.engine import Interrupted, Task, Tasks, execute

    if executor is None:
        return {key: write_figures(data, out) for key, (data, out) in cases.items()}
    files: dict[str, dict[str, list[str]]] = {key: {} for key in cases}

    def drawn(task: Task, result: dict) -> None:
        if "error" in result:
            raise RuntimeError(f"the figures in {cases[task.item][1]} could not be drawn: "
                               f"{result['error']}")
        files[task.item].update(result["files"])

    tasks = Tasks((Task(f"{key}figures/{i}", figures_task,
                        {"data": data, "out": str(out), "figures": names}, cost, key)
                   for key, (data, out) in cases.items()
                   for i, (cost, names) in enumerate(figure_groups(executor.capacity))),
                  on_result=drawn)
    try:
        execute(tasks, executor)
    except Interrupted:
        raise KeyboardInterrupt from None
    return {key: [f for name in FIGURES for f in files[key][name]] for key in cases}


def figure_groups(n: int) -> list[tuple[float, list[str]]]:
    """Every figure in at most ``n`` groups of about equal cost (``COST_S``), each (cost,
    names); the costliest figures are placed first, each into the cheapest group so far."""
    groups: list[tuple[float, list[str]]] = [(0.0, []) for _ in range(max(1, n))]
    for name in sorted(FIGURES, key=lambda f: -COST_S[f]):
        i = min(range(len(groups)), key=lambda g: groups[g][0])
        groups[i] = (groups[i][0] + COST_S[name], [*groups[i][1], name])
    return [g for g in groups if g[1]]


def fig7(data: dict, out: Path, names: list[str]) -> None:
    """Figure 7: S against speed per controller."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for controller, marker in CONTROLLERS:
        runs = [r for r in data["table2_runs"] if r["controller"] == controller]
        ax.scatter([r["speed_mm_s"] for r in runs],
                   [(r["s_left"] + r["s_right"]) / 2 for r in runs],
                   marker=marker, alpha=0.5, label=f"{controller.upper()} runs")
        f7 = [f for f in data["fig7"] if f["controller"] == controller]
        ax.plot([f["speed_mm_s"] for f in f7], [(f["s_left"] + f["s_right"]) / 2 for f in f7],
                marker=marker, label=f"{controller.upper()} mean")
    ax.set_xlabel("speed (mm/s)")
    ax.set_ylabel("effectiveness S (Eq. 5-7), mean of sides")
    ax.set_title("Figure 7 (simulated): front/back count differences")
    ax.legend()
    ax.grid(alpha=0.3)
    _save(fig, out, "fig7_effectiveness.png", names)


def fig8_fig10(data: dict, out: Path, names: list[str]) -> None:
    """Figures 8 and 10: end-point errors of the Table II winding runs, Baseline and ER2."""
    plt = _pyplot()
    for rule, fname, title in (("baseline", "fig8_baseline_winding.png",
                                "Figure 8 (simulated):\nBaseline, winding path"),
                               ("er2", "fig10_expert_rule_2.png",
                                "Figure 10 (simulated):\nExpert Rule #2, winding path")):
        fig, ax = plt.subplots(figsize=(5.5, 5.5))
        for controller, marker in CONTROLLERS:
            runs = [r for r in data["table2_runs"] if r["controller"] == controller]
            ax.scatter([r[rule]["x_mm"] for r in runs], [r[rule]["y_mm"] for r in runs],
                       marker=marker, s=60, label=controller.upper())
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("X error (mm, lateral)")
        ax.set_ylabel("Y error (mm, along the track)")
        ax.set_title(title)
        ax.legend()
        ax.grid(alpha=0.3)
        _save(fig, out, fname, names)


def fig9(data: dict, out: Path, names: list[str]) -> None:
    """Figure 9: Table I errors per rule, simulated beside the paper's."""
    plt = _pyplot()
    paper = load_table1()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for ax, path in zip(axes, ("straight", "winding"), strict=True):
        for rule, colour in (("baseline", "C0"), ("er1", "C1"), ("er2", "C2")):
            sim = [r for r in data["table1"] if r["path"] == path]
            pap = [r for r in paper if r["path"] == path]
            ax.scatter([r[rule]["x_mm"] for r in sim], [r[rule]["y_mm"] for r in sim],
                       color=colour, marker="o", label=f"{rule} simulated")
            ax.scatter([r[f"{rule}_x_mm"] for r in pap], [r[f"{rule}_y_mm"] for r in pap],
                       color=colour, marker="x", label=f"{rule} paper")
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_title(f"Table I, {path} path")
        ax.set_xlabel("X error (mm)")
        ax.set_ylabel("Y error (mm)")
        ax.grid(alpha=0.3)
    handles, labels = axes[1].get_legend_handles_labels()  # one legend for both panels
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8)
    fig.suptitle("Figure 9 (simulated vs paper): end-point errors of Table I")
    _tight_layout(fig, rect=(0, 0.1, 1, 0.95))
    fig.savefig(out / "fig9_table1_errors.png", dpi=120)
    plt.close(fig)
    names.append("fig9_table1_errors.png")


def run_sets(data: dict) -> list[tuple[str, list[dict]]]:
    """(title, rows) of the panels: winding under PID (Tables I and II), under CCC, straight."""
    rows = data["table1"] + data["table2_runs"]
    return [("winding, PID", [r for r in rows if r["path"] == "winding"
                              and r["controller"] == "pid"]),
            ("winding, CCC", [r for r in rows if r["path"] == "winding"
                              and r["controller"] == "ccc"]),
            ("straight, PID", [r for r in rows if r["path"] == "straight"])]


def _profiles(rows: list[dict], key: str, rule: str) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in r["mechanism"][key][rule]]
                     for r in rows], dtype=float)


def _along_path_figure(data: dict, out: Path, names: list[str], key: str, ylabel: str,
                       title: str, fname: str, rms: bool) -> None:
    """Per run set, each rule's profile along the track: the runs' mean (or RMS) and range."""
    plt = _pyplot()
    sets = [(t, rows) for t, rows in run_sets(data) if rows]
    fig, axes = plt.subplots(1, len(sets), figsize=(4.2 * len(sets), 4), squeeze=False)
    for ax, (panel, rows) in zip(axes[0], sets, strict=True):
        x = np.asarray(rows[0]["mechanism"]["progress_m"])
        for i, (rule, label) in enumerate(RULES):
            values = _profiles(rows, key, rule)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column
                mean = (np.sqrt(np.nanmean(values ** 2, axis=0)) if rms
                        else np.nanmean(values, axis=0))
                low, high = np.nanmin(values, axis=0), np.nanmax(values, axis=0)
            ax.plot(x, mean, color=f"C{i}", label=label)
            ax.fill_between(x, low, high, color=f"C{i}", alpha=0.12)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(f"{panel} ({len(rows)} runs)")
        ax.set_xlabel("progress along the track (m)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()  # one legend for every panel
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    line = "RMS" if rms else "mean"
    fig.suptitle(f"{title} (line: {line} over the runs; band: their range)")
    _tight_layout(fig, rect=(0, 0.08, 1, 0.95))
    fig.savefig(out / fname, dpi=120)
    plt.close(fig)
    names.append(fname)


def heading_along_path(data: dict, out: Path, names: list[str]) -> None:
    """Each rule's heading error (rule's heading minus the true yaw) along the track."""
    _along_path_figure(data, out, names, "heading_error_deg", "heading error (deg)",
                       "Heading error along the path", "mechanism_heading_error.png", rms=True)


def over_count_along_path(data: dict, out: Path, names: list[str]) -> None:
    """Each rule's counted minus true distance along the track."""
    _along_path_figure(data, out, names, "over_count_mm", "counted - true distance (mm)",
                       "Over-count along the path", "mechanism_over_count.png", rms=False)


def slip_against_turn_rate(data: dict, out: Path, names: list[str]) -> None:
    """The inner and outer wheels' mean interval slip per bin of |yaw rate|, winding runs."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for (panel, rows), style in zip(run_sets(data)[:2], ("-", "--"), strict=True):
        if not rows:
            continue
        edges = np.asarray(rows[0]["mechanism"]["slip_by_turn_rate"]["edges_rad_s"])
        centres = 0.5 * (edges[1:] + edges[:-1])
        for side, colour in (("outer", "C3"), ("inner", "C0")):
            values = np.array([[np.nan if v is None else v for v in
                                r["mechanism"]["slip_by_turn_rate"][side]] for r in rows])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column
                ax.plot(centres, np.nanmean(values, axis=0), style, marker="o", color=colour,
                        label=f"{side} wheels, {panel}")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("|yaw rate| (rad/s)")
    ax.set_ylabel("true slip per sampling interval")
    ax.set_title("Slip against turn rate (winding runs)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, out, "mechanism_slip_turn_rate.png", names)


def slip_pattern(data: dict, out: Path, names: list[str]) -> None:
    """Per run: how often one wheel of a side slips while the other tracks, against S, and the
    front/back slip correlation."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for (panel, rows), colour in zip(run_sets(data), ("C3", "C0", "C2"), strict=True):
        if not rows:
            continue
        s = [(r["s_left"] + r["s_right"]) / 2 for r in rows]
        axes[0].scatter(s, [100 * r["one_slips_other_tracks"] for r in rows], color=colour,
                        label=panel)
        axes[1].scatter([r["speed_mm_s"] for r in rows],
                        [r["front_back_slip_correlation"] for r in rows], color=colour,
                        label=panel)
    axes[0].set_xlabel("effectiveness S (mean of sides)")
    axes[0].set_ylabel("intervals: one wheel slips > 10 %, the other < 2 % (%)")
    axes[1].set_xlabel("speed (mm/s)")
    axes[1].set_ylabel("front/back correlation of interval slips")
    axes[1].axhline(0, color="k", lw=0.5)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Does one wheel of a side slip while the other tracks?")
    _save(fig, out, "mechanism_slip_pattern.png", names)


def slip_detection(data: dict, out: Path, names: list[str]) -> None:
    """Each run's precision and recall of the rules' slip decisions against the true slip
    (``experiments.scoring``): Fewest Pulses and Expert Rule #1."""
    from experiments.scoring import THRESHOLD

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for (panel, rows), colour in zip(run_sets(data), ("C3", "C0", "C2"), strict=True):
        for rule, marker in (("er1", "o"), ("fewest", "x")):
            points = [(r[f"{rule}_recall"], r[f"{rule}_precision"]) for r in rows
                      if np.isfinite(r.get(f"{rule}_recall", np.nan))
                      and np.isfinite(r.get(f"{rule}_precision", np.nan))]
            if points:
                recall, precision = zip(*points, strict=True)
                ax.scatter(recall, precision, color=colour, marker=marker,
                           label=f"{'Expert Rule #1' if rule == 'er1' else 'Fewest Pulses'}, "
                           f"{panel}")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("recall: true slips the rule left out")
    ax.set_ylabel("precision: left-out readings that truly slipped")
    ax.set_title(f"Slip decisions against true slip > {100 * THRESHOLD:.0f} % (per run)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    _save(fig, out, "mechanism_slip_detection.png", names)


#: Every figure by name, in report order.
FIGURES: dict[str, Callable[[dict, Path, list[str]], None]] = {
    f.__name__: f for f in (fig7, fig8_fig10, fig9, heading_along_path, over_count_along_path,
                            slip_against_turn_rate, slip_pattern, slip_detection)}
#: What each costs to draw and save, s (seed 1's full reproduction, one core of the 2-core
#: machine), to share them out among workers (``figure_groups``).
COST_S = {"fig7": 0.3, "fig8_fig10": 0.4, "fig9": 0.5, "heading_along_path": 0.9,
          "over_count_along_path": 0.9, "slip_against_turn_rate": 0.3, "slip_pattern": 0.4,
          "slip_detection": 0.3}
