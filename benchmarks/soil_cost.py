"""Benchmark: what the soil model costs per physics step of the rover on the track.

Target: at most 10 % of a physics step. One run of the paper's winding path is simulated and its
states recorded before every control period (as ``closed_loop.py`` does). Its ``model.xml`` is
loaded twice: with its soil, and with the soil plugin and its sensor deleted (``MjSpec.delete``).
The soil runs in two places of a step: its forces and sensor in the velocity stage
(``mj_fwdVelocity``, ``mj_sensorVel``) and its state update in the integrator's advance
(``mj_implicit``). From each recorded state both models time exactly those two parts, the rest of
the step (position stage, actuation, acceleration, the constraint solver) run untimed in between,
and the model with the soil also times a whole ``mj_step``. The soil's cost is the difference of
the timed parts, as a share of the whole step; --repeat passes over the states, alternating the
models, and the figure is the median. (Timing whole steps with and without the soil would not
do: without its forces the wheels rest on the floor and the constraint solver works differently
from the same states.)

    python benchmarks/soil_cost.py [--path winding] [--speed 400] [--repeat 7] [--robot NAME]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a plain checkout

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from closed_loop import StateRecorder, restore  # noqa: E402

from rover_sim import load_model  # noqa: E402
from rover_sim.config import RunConfig  # noqa: E402
from rover_sim.run_files import write_run  # noqa: E402
from rover_sim.runner import simulate  # noqa: E402
from rover_sim.soil.attach import INSTANCE  # noqa: E402


def without_soil(model_xml: Path) -> mujoco.MjModel:
    """The same model with the soil plugin and its sensor deleted."""
    spec = mujoco.MjSpec.from_file(str(model_xml))
    spec.delete(spec.sensor(INSTANCE))  # takes the plugin instance with it
    return spec.compile()


def soil_parts_s(model: mujoco.MjModel, states: list) -> float:
    """Seconds over ``states`` of the parts of a step where the soil runs: the velocity stage
    with its sensors, and the integration with the plugins' advance."""
    data, clock, elapsed = mujoco.MjData(model), time.perf_counter, 0.0
    for state, wheels in states:
        restore(model, data, state, wheels)
        mujoco.mj_fwdPosition(model, data)
        mujoco.mj_sensorPos(model, data)
        t0 = clock()
        mujoco.mj_fwdVelocity(model, data)
        mujoco.mj_sensorVel(model, data)
        elapsed += clock() - t0
        mujoco.mj_fwdActuation(model, data)
        mujoco.mj_fwdAcceleration(model, data)
        mujoco.mj_fwdConstraint(model, data)
        mujoco.mj_sensorAcc(model, data)
        t0 = clock()
        mujoco.mj_implicit(model, data)
        elapsed += clock() - t0
    return elapsed


def step_s(model: mujoco.MjModel, states: list) -> float:
    """Seconds over ``states`` of one whole ``mj_step`` from each."""
    data, clock, elapsed = mujoco.MjData(model), time.perf_counter, 0.0
    for state, wheels in states:
        restore(model, data, state, wheels)
        t0 = clock()
        mujoco.mj_step(model, data)
        elapsed += clock() - t0
    return elapsed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--path", default="winding")
    p.add_argument("--speed", type=float, default=400.0)
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--robot", default="pioneer-at", help="pioneer-at or rocker-bogie")
    args = p.parse_args()
    config = RunConfig(path=args.path, speed_mm_s=args.speed, seed=1, robot=args.robot)
    with tempfile.TemporaryDirectory() as tmp, StateRecorder(len(config.wheels)) as rec:
        run_dir = write_run(simulate(config), Path(tmp) / "run")
        soil, _ = load_model(run_dir / "model.xml")
        bare = without_soil(run_dir / "model.xml")
    if soil.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
        raise SystemExit("the benchmark times mj_implicit: the model must use implicitfast")
    states = rec.states
    shares, steps = [], []
    for _ in range(args.repeat):
        with_soil, without = soil_parts_s(soil, states), soil_parts_s(bare, states)
        steps.append(step_s(soil, states) / len(states))
        shares.append((with_soil - without) / len(states) / steps[-1])
    shares = np.array(shares)
    print(f"{args.robot} {args.path} {args.speed:g} mm/s, {len(states)} states: a step "
          f"{1e6 * min(steps):.2f} us (best), the soil {1e6 * np.median(shares) * min(steps):.2f}"
          f" us of it; the soil's share {100 * np.median(shares):.1f} % (passes "
          f"{100 * shares.min():.1f}-{100 * shares.max():.1f} %; target <= 10 %)")


if __name__ == "__main__":
    main()
