"""Benchmark: the closed-loop run (driver, controller, sensors, logging) against bare mj_step.

Target: the closed loop keeps at least 85 % of the steps per second of a bare
``mujoco.mj_step`` loop on the same ``model.xml``.

The cost of a physics step depends on the state (contacts, the soil under each wheel), so the
bare loop must step the same states. The closed-loop run records MuJoCo's integration state
(qpos, qvel, ctrl, applied forces, warm start, and the soil plugin's per-wheel states; its rut
grid, half a megabyte, is left as the bare loop's model has it: fresh sand, the same cost)
before each control period; the bare loop loads ``model.xml`` written by that run with
``rover_sim.load_model``, restores each recorded state (untimed) and times the same
``mj_step(model, data, nstep)`` call per control period. Both are timed in this one process,
alternating, --repeat pairs, so machine load affects both alike; the figure is the median ratio
of the pairs. The closed loop's time is the run's ``wall_time_s``: the loop (driver, encoders,
controller, mj_step, one sensor snapshot per period) and the derivation of its log, truth and
series afterwards.

    python benchmarks/closed_loop.py [--path winding] [--speed 400] [--controller pid]
                                     [--robot rocker-bogie] [--steering ackermann]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from rover_sim import load_model
from rover_sim.config import RunConfig
from rover_sim.run_files import write_run
from rover_sim.runner import simulate
from rover_sim.soil.attach import WHEEL_STATES as WHEEL_STATES_EACH

STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION) & ~int(mujoco.mjtState.mjSTATE_PLUGIN)


class StateRecorder:
    """Records the integration state before every ``mj_step`` call of a run (the soil's
    per-wheel states lead its plugin_state: ``n_wheels`` of them)."""

    def __init__(self, n_wheels: int):
        self.wheel_states = n_wheels * WHEEL_STATES_EACH
        self.states: list[np.ndarray] = []
        self.nsteps: list[int] = []
        self._original = mujoco.mj_step

    def __enter__(self):
        original, states, nsteps = self._original, self.states, self.nsteps
        wheel_states = self.wheel_states

        def mj_step(model, data, nstep=1):
            state = np.empty(mujoco.mj_stateSize(model, STATE))
            mujoco.mj_getState(model, data, state, STATE)
            states.append((state, data.plugin_state[:wheel_states].copy()))
            nsteps.append(nstep)
            original(model, data, nstep)

        mujoco.mj_step = mj_step
        return self

    def __exit__(self, *exc):
        mujoco.mj_step = self._original


def restore(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray,
            wheels: np.ndarray) -> None:
    """Put a recorded state back: MuJoCo's integration state, and the soil's per-wheel states
    where the model has the soil."""
    mujoco.mj_setState(model, data, state, STATE)
    if model.npluginstate:
        data.plugin_state[:len(wheels)] = wheels


def bare_steps_per_second(model_xml: Path, states: list[np.ndarray], nsteps: list[int]) -> float:
    """Bare stepping of ``model.xml`` from the recorded states: ``mj_step(nstep)`` per period as
    the simulator calls it; only the stepping is timed (restoring a state is not)."""
    model, data = load_model(model_xml)
    steps = 0
    elapsed = 0.0
    clock = time.perf_counter
    for (state, wheels), n in zip(states, nsteps, strict=True):
        restore(model, data, state, wheels)
        t0 = clock()
        mujoco.mj_step(model, data, n)
        elapsed += clock() - t0
        steps += n
    return steps / elapsed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--path", default="winding")
    p.add_argument("--speed", type=float, default=400.0)
    p.add_argument("--controller", default="pid")
    p.add_argument("--robot", default="pioneer-at", help="pioneer-at or rocker-bogie")
    p.add_argument("--steering", default="skid", help="skid or ackermann (steered robots)")
    p.add_argument("--repeat", type=int, default=7, help="closed/bare pairs; the median ratio "
                   "is the figure (shared machines: single pairs vary by +-5 %%)")
    p.add_argument("--timestep", type=float, default=None, help="physics step, s (default: the "
                   "run default); a smaller step puts more physics between control periods")
    args = p.parse_args()
    config = RunConfig(path=args.path, speed_mm_s=args.speed, controller=args.controller, seed=1,
                       robot=args.robot, steering=args.steering)
    if args.timestep is not None:
        config = config.with_overrides({"timestep_s": args.timestep})
    closed, bare = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            result = simulate(config)  # the measured run: no recording hooks
            steps = result.info["physics_steps"]
            closed.append(steps / result.info["wall_time_s"])
            if i == 0:
                with StateRecorder(len(config.wheels)) as rec:
                    recorded = simulate(config)
                run_dir = write_run(recorded, Path(tmp) / "run")
            bare.append(bare_steps_per_second(run_dir / "model.xml", rec.states, rec.nsteps))
            print(f"repeat {i + 1}: closed loop {closed[-1]:7.0f} steps/s, bare mj_step "
                  f"{bare[-1]:7.0f} steps/s, ratio {closed[-1] / bare[-1]:.3f}", flush=True)
    ratios = np.array(closed) / np.array(bare)
    print(f"{args.robot} {args.steering} {args.path} {args.speed:g} mm/s {args.controller}: "
          f"{steps} physics steps per run; "
          f"best closed loop {max(closed):.0f} steps/s, best bare {max(bare):.0f} steps/s, "
          f"ratio of bests {max(closed) / max(bare):.3f}, median ratio {np.median(ratios):.3f} "
          f"(pairs {ratios.min():.3f}-{ratios.max():.3f}; target >= 0.85)")


if __name__ == "__main__":
    main()
