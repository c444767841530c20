"""A refactoring keeps behaviour: one run's files, byte for byte.

The digests are of ``rover-sim run --path winding --speed 600 --seed 7``. They were first taken
on the code before a restructuring (which left them unchanged), taken again when the sand
became the terramechanics soil model at a 1 ms step, and again when the track was calibrated
(a 2 cm layer, friction angle 33 deg, 1.5 mm roughness), and again when the soil's slip states
were relaxed with each step's new velocities (semi-implicit Euler), and again when the floor's
contact impedance came to start from zero at touch and the step became 5 ms (converged); a
change that alters the physics, the sensors, the driver or the file format must say so by
updating them in its own commit.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys

PINNED = {
    "log.csv": "0837b6b149ea06406566a7ea83fadfc5f19dcea318ee4c4a22507b1bcb5d9536",
    "truth.csv": "369a86c62f9f4ec1288fd57bdd5bcce4d531004e839263c88923676fe682293d",
}


def test_a_run_gives_the_pinned_bytes(tmp_path):
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "cli", "run", "--path", "winding",
                    "--speed", "600", "--seed", "7", "--out", str(out), "--quiet"],
                   check=True, capture_output=True)
    digests = {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in PINNED}
    assert digests == PINNED
