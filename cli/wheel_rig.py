"""Run the single-wheel rig: one wheel on fresh, flat sand at a given load, slip and slip angle.

The terramechanics test bench (Ding et al. 2011, Ishigami et al. 2007), simulated in MuJoCo with
the rover's soil model: a carriage travels at constant speed; the wheel, free to move vertically
under the load, turns at the rate of the slip asked for (s = (omega r - v)/(omega r) driving,
(omega r - v)/v braking). Every figure is a steady-state mean over the second half of a pass:

  sinkage_m          depth of the wheel below the surface it meets, m
  drawbar_pull_n     thrust minus motion resistance (the soil's force along the wheel), N
  driving_torque_nm  the torque that turns the wheel against the soil, N m
  side_force_n       the soil's lateral force (+ to the wheel's left), N
  normal_load_n      the load the sand carries, N
  floor_load_n       the load the floor under a thin layer carries (sampled every 10 ms; the
                     sand's and the floor's make --load-n to within about 20 %), N
  physics_steps      steps of the pass
  timestep_s         the physics step, s: 1 ms, or shorter where the wheel spins fast (slip
                     near 1), so that it turns at most 0.05 rad a step; a slip that would need
                     more than 2 M steps a pass (above 0.9998 for the Pioneer's wheel) is
                     refused, saying so

With --passes N each pass runs in the rut the earlier ones left ("passes": one object per pass;
the top level is the last pass). With --json the last line of stdout is one JSON object.
A list of slips (--slip 0,0.1,0.2) runs each and writes the curves researchers plot (drawbar
pull / W, torque and sinkage against slip) into --out DIR as curves.csv and curves.png.

Examples:
  rover-sim wheel-rig --soil lll-dry-sand --load-n 64 --slip 0.2 --json
  rover-sim wheel-rig --soil lete-sand --load-n 80 --slip 0,0.1,0.2,0.3,0.5 --out rig/lete
  rover-sim wheel-rig --soil track --load-n 64 --slip 0.1 --passes 2 --json
  rover-sim wheel-rig --soil lll-dry-sand --load-n 64 --slip 0.1 --slip-angle-deg 10 --json
  rover-sim wheel-rig --soil lll-dry-sand --load-n 64 --slip=-0.2,0,0.2 --out rig/towed
                                   (a list starting with a negative slip needs --slip=)
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from pathlib import Path

from cli.run import parse_sets, set_error
from rover_sim.config import ALIASES, section_from_dict
from rover_sim.soil.presets import PRESETS, SoilConfig

#: The RigConfig fields an option of the same name (--load-n, --slip, ...) gives.
OPTION_FIELDS = ("load_n", "slip", "slip_angle_deg", "radius_m", "width_m", "speed_mm_s",
                 "passes")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--soil", default="track", choices=list(PRESETS), metavar="PRESET",
                   help="the sand: " + ", ".join(PRESETS) + " (default track)")
    p.add_argument("--load-n", type=float, required=True, metavar="W",
                   help="vertical load the sand carries, wheel included, N")
    p.add_argument("--slip", required=True, metavar="S[,S...]",
                   help="slip ratio in (-1, 1), or a comma-separated list of them")
    p.add_argument("--slip-angle-deg", type=float, default=0.0, metavar="A",
                   help="the wheel's heading against its travel, deg (default 0)")
    p.add_argument("--radius-m", type=float, default=None, metavar="R",
                   help="wheel radius, m (default: the Pioneer AT's)")
    p.add_argument("--width-m", type=float, default=None, metavar="B",
                   help="wheel width, m (default: the Pioneer AT's)")
    p.add_argument("--speed-mm-s", type=float, default=100.0, metavar="V",
                   help="the carriage's speed, mm/s (default 100)")
    p.add_argument("--passes", type=int, default=1, metavar="N",
                   help="passes over the same sand, each in the earlier ones' rut (default 1)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a soil parameter, e.g. bekker_n=1.0, shear_modulus_m=0.02 "
                   "or friction=0.65 (tan of the friction angle)")
    p.add_argument("--json", action="store_true", help="the result as one JSON line")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="with a list of slips: where curves.csv and curves.png go (required)")
    p.add_argument("--force", action="store_true", help="let --out replace an earlier one")


def slips(text: str) -> list[float]:
    """``--slip`` as a list of numbers (one ValueError line naming the bad item)."""
    out = []
    for item in text.split(","):
        try:
            out.append(float(item))
        except ValueError:
            raise ValueError(f"--slip: {item.strip()!r} is not a number") from None
    return out


def soil_from_args(args: argparse.Namespace) -> SoilConfig:
    """The rig's sand: --soil and the soil parameters of --set (``friction`` too, the sand's
    friction coefficient: ``rover_sim.config.ALIASES``)."""
    overrides = parse_sets(args.set)
    fields = set(SoilConfig.__dataclass_fields__) - {"preset"}
    words = {alias for alias, to in ALIASES.items() if to.section == "soil"}
    for key in overrides:
        name = key.removeprefix("soil.")
        if name not in fields | words:
            raise ValueError(f"--set {key}: not a soil parameter (choose from "
                             f"{', '.join(sorted(fields | words))})")
    data = {key.removeprefix("soil."): value for key, value in overrides.items()}
    try:
        return section_from_dict("soil", {"preset": args.soil, **data})
    except ValueError as exc:
        raise set_error(exc, overrides) from None


def main(args: argparse.Namespace) -> int:
    from rover_sim.wheel_rig import RigConfig, physics_step, pioneer_wheel, run_rig

    values = slips(args.slip)
    if args.force and args.out is None:
        raise ValueError("--force: only with --out DIR (it lets a list's curves replace an "
                         "earlier one's)")
    if len(values) == 1 and args.out is not None:
        raise ValueError(f"--out {args.out}: only with a list of slips (--slip 0,0.1,0.2), "
                         "whose curves it holds; one slip's result is printed")
    soil = soil_from_args(args)
    try:
        configs = [RigConfig(soil=soil, load_n=args.load_n, slip=s,
                             slip_angle_deg=args.slip_angle_deg, radius_m=args.radius_m,
                             width_m=args.width_m, speed_mm_s=args.speed_mm_s,
                             passes=args.passes) for s in values]
    except ValueError as exc:  # name the option the user typed, beside the parameter
        field = str(exc).split(" ", 1)[0]
        if field in OPTION_FIELDS:
            raise ValueError(f"--{field.replace('_', '-')}: {exc}") from None
        raise
    if len(values) > 1:
        from rover_sim.run_files import check_out_dir

        if args.out is None:
            raise ValueError("a list of slips writes curves: give --out DIR")
        check_out_dir(args.out, force=args.force, marker="curves.csv")
    radius = args.radius_m or pioneer_wheel()[0]
    for config in configs:  # every slip checked before the first runs
        step = physics_step(config, radius)
        if step < config.timestep_s:
            steps = config.passes * config.length_m / (config.speed_mm_s / 1000) / step
            print(f"slip {config.slip:g}: the wheel spins fast; the rig steps at "
                  f"{step * 1e6:.3g} us to resolve it ({steps:.3g} steps)", file=sys.stderr)
    results = []
    for config in configs:
        results.append(run_rig(config))
        if not args.json and len(values) > 1:
            print(f"slip {config.slip:+.3f}: sinkage {1000 * results[-1]['sinkage_m']:.1f} mm, "
                  f"drawbar pull {results[-1]['drawbar_pull_n']:.2f} N", file=sys.stderr)
    if len(values) > 1:
        write_curves(results, args.out, soil.preset, args.load_n)
    final = results[0] if len(results) == 1 else {"soil": soil.describe(), "runs": results}
    if len(results) == 1:
        final["soil"] = soil.describe()
    print(json.dumps(final) if args.json else json.dumps(final, indent=1))
    return 0


def write_curves(results: list[dict], out: Path, preset: str, load_n: float) -> None:
    """curves.csv (one row per slip) and curves.png (DP/W, torque, sinkage against slip)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rover_sim.atomic import atomic_directory

    columns = ["slip", "load_n", "sinkage_m", "drawbar_pull_n", "driving_torque_nm",
               "side_force_n", "normal_load_n", "floor_load_n", "physics_steps", "timestep_s"]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(results)
    s = [r["slip"] for r in results]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    for ax, (key, label, scale) in zip(axes, (
            ("drawbar_pull_n", "drawbar pull / W", 1 / load_n),
            ("driving_torque_nm", "driving torque (N m)", 1.0),
            ("sinkage_m", "sinkage (mm)", 1000.0)), strict=True):
        ax.plot(s, [scale * r[key] for r in results], marker="o")
        ax.set_xlabel("slip ratio")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle(f"single-wheel rig: {preset}, W = {load_n:g} N")
    fig.tight_layout()
    with atomic_directory(out) as tmp:
        (tmp / "curves.csv").write_text(text.getvalue())
        fig.savefig(tmp / "curves.png", dpi=110)
    plt.close(fig)
