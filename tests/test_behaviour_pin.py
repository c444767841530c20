"""A refactoring keeps behaviour: one run's files, byte for byte.

The digests are of ``rover-sim run --path winding --speed 600 --seed 7``. They were first taken
on the code before a restructuring (which left them unchanged), taken again when the sand
became the terramechanics soil model at a 1 ms step, and again when the track was calibrated
(a 2 cm layer, friction angle 33 deg, 1.5 mm roughness), and again when the soil's slip states
were relaxed with each step's new velocities (semi-implicit Euler), and again when the floor's
contact impedance came to start from zero at touch and the step became 5 ms (converged), and
again when the soil's rolling terms came to follow the travel direction (2026-12-20); a
change that alters the physics, the sensors, the driver or the file format must say so by
updating them in its own commit.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys

PINNED = {
    "log.csv": "39afbca6f957c8d2244e38f5480bf7ea503840ec422780b5aa6f93af928f6195",
    "truth.csv": "b32ec19f4d84022b1c88e0c058f425974f496d9cb50626c19d60ce4de822580e",
}


def test_a_run_gives_the_pinned_bytes(tmp_path):
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "cli", "run", "--path", "winding",
                    "--speed", "600", "--seed", "7", "--out", str(out), "--quiet"],
                   check=True, capture_output=True)
    digests = {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in PINNED}
    assert digests == PINNED
