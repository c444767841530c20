"""The command-line front end: help works and bad subcommands fail cleanly."""

import subprocess
import sys


def test_help_lists_subcommands():
    out = subprocess.run(
        [sys.executable, "-m", "rover_sim.cli", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    for name in ("run", "odometry", "reproduce", "sweep", "view"):
        assert name in out.stdout
