"""Benchmark: the closed-loop run (driver, controller, sensors, logging) against bare mj_step.

Target (issue 19): the closed loop keeps at least 95 % of the steps per second of a bare
``mujoco.mj_step`` loop on the same ``model.xml``. Printed for each wheel firmware
(``RunConfig.firmware``): "python", the numpy controller between ``mj_step`` calls, and
"compiled", the ``rover_sim.firmware`` plugin inside them (its model.xml carries the plugin, so
its bare loop steps the firmware too: the same ``mj_step`` calls, with its state restored).

The cost of a physics step depends on the state (contacts, the soil under each wheel), so the
bare loop must step the same states. The closed-loop run records MuJoCo's integration state
(qpos, qvel, ctrl, applied forces, warm start, the soil plugin's per-wheel states and the
firmware plugin's whole state; the soil's rut grid, half a megabyte, is left as the bare loop's
model has it: fresh sand, the same cost) before each ``mj_step`` call (one per control period
with the python firmware, one per operator decision with the compiled one); the bare loop
loads ``model.xml`` written by that run with ``rover_sim.load_model``, restores each recorded
state (untimed) and times the same ``mj_step(model, data, nstep)`` call. Both are timed in
this one process, alternating, --repeat pairs, after an untimed warm-up run, so machine load
affects both alike; the figure is the median ratio of the pairs. The closed loop's time is the
run's ``wall_time_s``: the loop (driver, encoders, controller, mj_step, the sensor snapshots)
and the derivation of its log, truth and series afterwards. A second figure needs no replay:
the share of the run's own time spent inside its ``mj_step`` calls (each call timed in the
measured run). ``--clock cpu`` (the default) reads both on the process's CPU clock instead of
the wall clock (the runner's timer swapped for ``time.process_time``): on a machine shared with
other work, wall-clock pairs vary by a factor of two.

    python benchmarks/closed_loop.py [--path winding] [--speed 400] [--controller pid]
                                     [--robot rocker-bogie] [--steering ackermann]
                                     [--firmware python compiled]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import types
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a plain checkout

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import rover_sim.runner  # noqa: E402
from rover_sim import load_model  # noqa: E402
from rover_sim.config import RunConfig  # noqa: E402
from rover_sim.episode import SETTLE_S  # noqa: E402
from rover_sim.firmware import FirmwareMode  # noqa: E402
from rover_sim.firmware.attach import INSTANCE as FIRMWARE  # noqa: E402
from rover_sim.run_files import write_run  # noqa: E402
from rover_sim.runner import simulate  # noqa: E402
from rover_sim.soil.attach import INSTANCE as SOIL  # noqa: E402
from rover_sim.soil.attach import WHEEL_STATES as WHEEL_STATES_EACH  # noqa: E402

STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION) & ~int(mujoco.mjtState.mjSTATE_PLUGIN)


def plugin_states(model: mujoco.MjModel, data: mujoco.MjData, n_wheels: int
                  ) -> dict[str, np.ndarray]:
    """Copies of the plugin states a step's cost depends on, by instance name: the soil's
    per-wheel states (they lead its plugin_state) and the firmware's whole state, where the
    model has them."""
    out = {}
    for name, size in ((SOIL, n_wheels * WHEEL_STATES_EACH), (FIRMWARE, None)):
        pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, name)
        if pid >= 0:
            adr = int(model.plugin_stateadr[pid])
            size = int(model.plugin_statenum[pid]) if size is None else size
            out[name] = data.plugin_state[adr:adr + size].copy()
    return out


class StepTimer:
    """Times every ``mj_step`` call of a run on ``clock`` (two clock reads a call), so that the
    share of the run's own time spent stepping can be told from the run itself."""

    def __init__(self, clock):
        self.clock, self.calls = clock, []
        self._original = mujoco.mj_step

    def __enter__(self):
        original, clock, calls = self._original, self.clock, self.calls

        def mj_step(model, data, nstep=1):
            t0 = clock()
            original(model, data, nstep)
            calls.append((nstep, clock() - t0))

        mujoco.mj_step = mj_step
        return self

    def __exit__(self, *exc):
        mujoco.mj_step = self._original

    def loop_seconds(self, settle_steps: int) -> float:
        """Seconds in the calls after the first ``settle_steps`` steps (the settle, which the
        run's wall_time_s does not cover)."""
        steps, total = 0, 0.0
        for nstep, seconds in self.calls:
            if steps >= settle_steps:
                total += seconds
            steps += nstep
        return total


class StateRecorder:
    """Records the integration state and the plugin states (``plugin_states``) before every
    ``mj_step`` call of a run."""

    def __init__(self, n_wheels: int):
        self.n_wheels = n_wheels
        self.states: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
        self.nsteps: list[int] = []
        self._original = mujoco.mj_step

    def __enter__(self):
        original, states, nsteps = self._original, self.states, self.nsteps
        n_wheels = self.n_wheels

        def mj_step(model, data, nstep=1):
            state = np.empty(mujoco.mj_stateSize(model, STATE))
            mujoco.mj_getState(model, data, state, STATE)
            states.append((state, plugin_states(model, data, n_wheels)))
            nsteps.append(nstep)
            original(model, data, nstep)

        mujoco.mj_step = mj_step
        return self

    def __exit__(self, *exc):
        mujoco.mj_step = self._original


def restore(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray,
            plugins: dict[str, np.ndarray]) -> None:
    """Put a recorded state back: MuJoCo's integration state and the plugin states of the
    instances the model has (a model without the soil skips the soil's)."""
    mujoco.mj_setState(model, data, state, STATE)
    for name, values in plugins.items():
        pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, name)
        if pid >= 0:
            adr = int(model.plugin_stateadr[pid])
            data.plugin_state[adr:adr + len(values)] = values


def bare_steps_per_second(model_xml: Path, states: list, nsteps: list[int],
                          clock=time.perf_counter) -> float:
    """Bare stepping of ``model.xml`` from the recorded states: ``mj_step(nstep)`` per period as
    the simulator calls it; only the stepping is timed (restoring a state is not)."""
    model, data = load_model(model_xml)
    steps = 0
    elapsed = 0.0
    for (state, plugins), n in zip(states, nsteps, strict=True):
        restore(model, data, state, plugins)
        t0 = clock()
        mujoco.mj_step(model, data, n)
        elapsed += clock() - t0
        steps += n
    return steps / elapsed


@contextmanager
def python_operator(on: bool = True):
    """Within the block a compiled-firmware run decides in Python (one ``mj_step`` call per
    decision, each seen by the recorder and the timer) instead of in C
    (``rover_sim.firmware.operator``): the same trajectory, bit for bit
    (tests/test_compiled_operator.py)."""
    original = rover_sim.runner.compiled_operator
    if on:
        rover_sim.runner.compiled_operator = lambda episode: False
    try:
        yield
    finally:
        rover_sim.runner.compiled_operator = original


def measure(config: RunConfig, repeat: int, tmp: Path, clock=time.perf_counter,
            operator: str = "compiled"):
    """``repeat`` pairs of (closed-loop run, bare replay of its recorded mj_step calls), both
    timed by ``clock``: (closed steps/s, bare steps/s, the share of each run's time inside its
    own mj_step calls (NaN where the loop's calls are made in C), physics steps per run).
    ``operator`` "python" has a compiled-firmware run decide in Python."""
    rover_sim.runner.time = types.SimpleNamespace(perf_counter=clock)  # the run's own timer
    # The recorded run comes first: it also warms the process (lazy imports such as
    # scipy.signal's in the gyro, caches), which a first timed run would pay. It decides in
    # Python, so that the recorder sees every mj_step call the timed runs make.
    with python_operator(), StateRecorder(len(config.wheels)) as rec:
        recorded = simulate(config)
    run_dir = write_run(recorded, tmp / f"run_{config.firmware}")
    closed, bare, shares = [], [], []
    settle_steps = int(round(SETTLE_S / config.timestep_s))
    for i in range(repeat):
        with python_operator(operator == "python"), StepTimer(clock) as timer:
            result = simulate(config)  # the measured run: two clock reads per mj_step added
        steps = result.info["physics_steps"]
        closed.append(steps / result.info["wall_time_s"])
        stepped = timer.loop_seconds(settle_steps)
        shares.append(stepped / result.info["wall_time_s"] if stepped else np.nan)
        bare.append(bare_steps_per_second(run_dir / "model.xml", rec.states, rec.nsteps, clock))
        share = "n/a (its loop steps in C)" if np.isnan(shares[-1]) else f"{shares[-1]:.3f}"
        print(f"{config.firmware} repeat {i + 1}: closed loop {closed[-1]:7.0f} steps/s, bare "
              f"mj_step {bare[-1]:7.0f} steps/s, ratio {closed[-1] / bare[-1]:.3f}, mj_step's "
              f"share of the run {share}", flush=True)
    return np.array(closed), np.array(bare), np.array(shares), steps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--path", default="winding")
    p.add_argument("--speed", type=float, default=400.0)
    p.add_argument("--controller", default="pid")
    p.add_argument("--robot", default="pioneer-at", help="pioneer-at or rocker-bogie")
    p.add_argument("--steering", default="skid", help="skid or ackermann (steered robots)")
    p.add_argument("--firmware", nargs="+", default=[str(m) for m in FirmwareMode],
                   help="the wheel firmwares to time (RunConfig.firmware); default both")
    p.add_argument("--repeat", type=int, default=7, help="closed/bare pairs; the median ratio "
                   "is the figure (shared machines: single pairs vary by +-5 %%)")
    p.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                   help="time both on the process's CPU clock (default) or the wall clock")
    p.add_argument("--timestep", type=float, default=None, help="physics step, s (default: the "
                   "run default); a smaller step puts more physics between control periods")
    p.add_argument("--operator", choices=("compiled", "python"), default="compiled",
                   help="where a compiled-firmware run's operator decides: in C (the default "
                   "for skid steering) or in Python between mj_step calls (the loop before)")
    args = p.parse_args()
    summary = []
    with tempfile.TemporaryDirectory() as tmp:
        for firmware in args.firmware:
            config = RunConfig(path=args.path, speed_mm_s=args.speed, controller=args.controller,
                               seed=1, robot=args.robot, steering=args.steering,
                               firmware=firmware)
            if args.timestep is not None:
                config = config.with_overrides({"timestep_s": args.timestep})
            clock = time.process_time if args.clock == "cpu" else time.perf_counter
            closed, bare, shares, steps = measure(config, args.repeat, Path(tmp), clock,
                                                  args.operator)
            ratios = closed / bare
            where = " (operator in Python)" if args.operator == "python" else ""
            summary.append(
                f"{args.robot} {args.steering} {args.path} {args.speed:g} mm/s {args.controller} "
                f"firmware {firmware}{where}: {steps} physics steps per run; best closed loop "
                f"{closed.max():.0f} steps/s, best bare {bare.max():.0f} steps/s, ratio of bests "
                f"{closed.max() / bare.max():.3f}, median ratio {np.median(ratios):.3f} (pairs "
                f"{ratios.min():.3f}-{ratios.max():.3f}; {args.clock} clock; target >= 0.95); "
                + (f"inside the run mj_step's share {np.median(shares):.3f} (runs "
                   f"{shares.min():.3f}-{shares.max():.3f})" if not np.isnan(shares).any()
                   else "its loop's mj_step calls are made in C (no share)"))
    print("\n".join(summary))


if __name__ == "__main__":
    main()
