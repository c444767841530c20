"""Benchmark: the closed-loop run (driver, controller, sensors, logging) against bare mj_step.

Target (issue 2): the closed loop keeps at least 85 % of the steps per second of a bare
``mujoco.mj_step`` loop on the same ``model.xml``. The bare loop replays the closed loop's own
inputs (motor commands and rolling-resistance forces, recorded per control period) open loop, so
both step the same kind of contact load. Both are measured in this one process, alternating,
best of --repeat, so machine load affects both alike.

    python benchmarks/closed_loop.py [--path winding] [--speed 400] [--controller pid]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from rover_sim.config import RunConfig
from rover_sim.run_files import write_run
from rover_sim.runner import simulate
from rover_sim.simulation import Simulation


class Recorder:
    """Wraps ``Simulation.control_step`` to keep each period's ctrl and applied forces."""

    def __init__(self):
        self.ctrl, self.xfrc = [], []
        self._original = Simulation.control_step

    def __enter__(self):
        recorder = self

        def control_step(sim, u):
            recorder._original(sim, u)
            recorder.ctrl.append(sim.data.ctrl.copy())
            recorder.xfrc.append(sim.data.xfrc_applied.copy())

        Simulation.control_step = control_step
        return self

    def __exit__(self, *exc):
        Simulation.control_step = self._original


def bare_steps_per_second(model_xml: Path, ctrl: np.ndarray, xfrc: np.ndarray,
                          nstep: int) -> tuple[float, int]:
    """A bare loop: mj_step one step at a time, inputs replayed per control period."""
    model = mujoco.MjModel.from_xml_path(str(model_xml))
    data = mujoco.MjData(model)
    steps = 0
    t0 = time.perf_counter()
    for u, f in zip(ctrl, xfrc, strict=True):
        data.ctrl[:] = u
        data.xfrc_applied[:] = f
        for _ in range(nstep):
            mujoco.mj_step(model, data)
        steps += nstep
    return steps / (time.perf_counter() - t0), steps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--path", default="winding")
    p.add_argument("--speed", type=float, default=400.0)
    p.add_argument("--controller", default="pid")
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    config = RunConfig(path=args.path, speed_mm_s=args.speed, controller=args.controller, seed=1)
    closed, bare = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            with Recorder() as rec:
                result = simulate(config)
            steps = result.info["physics_steps"]
            closed.append(steps / result.info["wall_time_s"])
            if i == 0:
                run_dir = write_run(result, Path(tmp) / "run")
            rate, _ = bare_steps_per_second(run_dir / "model.xml", np.array(rec.ctrl),
                                            np.array(rec.xfrc), config.physics_steps_per_control)
            bare.append(rate)
            print(f"repeat {i + 1}: closed loop {closed[-1]:8.0f} steps/s, bare mj_step "
                  f"{bare[-1]:8.0f} steps/s, ratio {closed[-1] / bare[-1]:.3f}", flush=True)
    ratios = np.array(closed) / np.array(bare)
    print(f"{args.path} {args.speed:g} mm/s {args.controller}: {steps} physics steps per run; "
          f"best closed loop {max(closed):.0f} steps/s, best bare {max(bare):.0f} steps/s, "
          f"ratio of bests {max(closed) / max(bare):.3f}, median ratio {np.median(ratios):.3f} "
          "(target >= 0.85)")


if __name__ == "__main__":
    main()
