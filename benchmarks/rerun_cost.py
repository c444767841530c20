"""What recording a run for Rerun costs: wall time of one run without and with the recording.

The same configuration is simulated twice (``simulate`` alone, then ``simulate(keep=True)``, the
rules' paths and ``record_run``, as `rover-sim run --rerun FILE.rrd` does) and the ratio printed;
the target is a recorded run costing little more than an unrecorded one. The recording step
alone is also timed on a run directory (what `rover-sim view DIR` does when DIR has no recording
yet).

  python benchmarks/rerun_cost.py                       winding path at 600 mm/s, seed 1
  python benchmarks/rerun_cost.py --path straight --speed 1500 --repeat 3
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a plain checkout

from cli.view import trajectories_of  # noqa: E402
from experiments.evaluation import own_calibration, rule_paths  # noqa: E402
from rover_sim.config import RunConfig  # noqa: E402
from rover_sim.paths import PathName  # noqa: E402
from rover_sim.rerun_log import record_run  # noqa: E402
from rover_sim.run_files import write_run  # noqa: E402
from rover_sim.runner import simulate  # noqa: E402


def timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--path", default="winding", choices=list(PathName))
    p.add_argument("--speed", type=float, default=600.0, metavar="MM_PER_S")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--repeat", type=int, default=1, help="best of N of each (default 1)")
    a = p.parse_args()
    config = RunConfig(path=a.path, speed_mm_s=a.speed, seed=a.seed)
    simulate(RunConfig(path="straight", speed_mm_s=1500.0, seed=0))  # warm-up (imports, caches)

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        plain, recorded, record_only, from_dir = [], [], [], []
        size = 0
        for k in range(a.repeat):
            wall, _ = timed(lambda: simulate(config))
            plain.append(wall)
            rrd = tmp / f"run{k}.rrd"

            def simulate_and_record(rrd=rrd):
                result = simulate(config, keep=True)

                def record():
                    calibration, _ = own_calibration(result.log, result.info)
                    record_run(result, rrd,
                               trajectories=rule_paths(result.log, result.info, calibration))

                rec_wall, _ = timed(record)
                return result, rec_wall

            wall, (result, rec_wall) = timed(simulate_and_record)
            recorded.append(wall)
            record_only.append(rec_wall)
            size = rrd.stat().st_size
            run_dir = write_run(result, tmp / f"dir{k}")
            wall, _ = timed(lambda run_dir=run_dir: record_run(
                run_dir, tmp / "from_dir.rrd", trajectories=trajectories_of(run_dir)))
            from_dir.append(wall)

    rows = len(result.log["t"])
    print(f"config: {a.path} {a.speed:g} mm/s seed {a.seed}: {result.info['sim_time_s']:.1f} s "
          f"simulated, {rows} log rows; best of {a.repeat}")
    print(f"run without recording:   {min(plain):7.3f} s")
    print(f"run with recording:      {min(recorded):7.3f} s  "
          f"(record_run {min(record_only):.3f} s, {size / 1e6:.2f} MB)")
    print(f"ratio with / without:    {min(recorded) / min(plain):7.3f}  "
          "(target: little more than 1)")
    print(f"record_run from run dir: {min(from_dir):7.3f} s "
          "(read the CSVs, rebuild the track from model.xml)")


if __name__ == "__main__":
    main()
