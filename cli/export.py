"""Write a saved run in another tool's format.

DIR is a run directory written by `rover-sim run --out DIR`.

--format tum: --out is a directory that gets truth.tum and one file per odometry rule
(baseline.tum, fewest.tum, er1.tum, er2.tum, gyro-heading.tum), each line
"timestamp x y z qx qy qz qw" (s, m, unit quaternion) in the run's start frame (x forward,
y left), as evo reads them (`evo_traj tum *.tum --ref truth.tum`, `evo_ape tum truth.tum
er1.tum`). The rules' paths are those `rover-sim plot` and `rover-sim view` draw: track widths
fitted on the run's own log against its gyro (the firmware's where it turns too little), so
evo's end-point error is the plot's.

--format mcap: --out is one FILE.mcap, a ROS 2 bag (needs `pip install 'rover-sim[ros]'`):
/joint_states (sensor_msgs/JointState: each wheel, named as its encoder lf, lb, ..., at the
middle of its encoder count, (count + 1/2) 2 pi / N rad, at the log rate), /imu (sensor_msgs/Imu:
the gyro's angular_velocity.z; orientation and acceleration marked not provided),
/odometry/truth and /odometry/<rule> (nav_msgs/Odometry in frame odom, the same paths as the TUM
files; gyro-heading as gyro_heading), /tf (odom -> base_link, the truth), and run.json and the
track widths used as metadata (rover_sim.run, rover_sim.calibration). Stamps are s from the
start. It opens in Foxglove (Open local file) and reads back with rosbags; `rover-sim odometry
FILE.mcap --joint-states /joint_states --wheel lf=lf ... --imu /imu --counts-per-rev N
--sample-rate HZ` gives the run's log back (without a steered run's share_ columns, which no
ROS message carries: such a bag reads back as skid steering).

A TUM --out is replaced only with --force, and only if it holds nothing but an earlier TUM
export, unchanged (its manifest.json says so); anything you put beside it keeps it. An MCAP
--out is replaced only with --force, and only if it is an MCAP file. Bad input: one line on
stderr, exit status 2.

Examples:
  rover-sim export runs/w200 --format tum --out w200_tum
  rover-sim export runs/w200 --format mcap --out w200.mcap
  evo_ape tum w200_tum/truth.tum w200_tum/er1.tum
"""

from __future__ import annotations

import argparse
from pathlib import Path

FORMATS = ("mcap", "tum")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, metavar="DIR", help="a run directory (has run.json)")
    p.add_argument("--format", required=True, choices=FORMATS,
                   help="mcap: one ROS 2 bag FILE.mcap (Foxglove, rosbags); tum: a directory of "
                   "TUM trajectory files (evo)")
    p.add_argument("--out", type=Path, required=True, metavar="PATH",
                   help="where to write the export (mcap: FILE.mcap; tum: a directory)")
    p.add_argument("--force", action="store_true",
                   help="replace an earlier export of the same format at --out")


def main(args: argparse.Namespace) -> int:
    from experiments.export import write_mcap, write_tum
    from rover_sim.run_files import read_run

    files = read_run(args.run_dir)  # first: a wrong DIR is named as such
    if args.out.resolve() == args.run_dir.resolve():
        raise ValueError(f"--out {args.out} is the run directory; choose a new one")
    if args.format == "mcap":
        print(write_mcap(files, args.out, force=args.force))
        if args.out.resolve().parent == args.run_dir.resolve():  # as reproduce --export does
            from rover_sim.atomic import add_to_manifest

            add_to_manifest(args.run_dir, args.out.name)  # run --force may replace it still
        return 0
    written = write_tum(files, args.out, force=args.force)
    for path in written:
        print(path)
    return 0
