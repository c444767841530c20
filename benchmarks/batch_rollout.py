"""Benchmark: many runs in lockstep in one process against the same runs one after another.

Issue 19, item 5 ("Batches, if they pay"): would sweeps and the calibration study gain from
stepping a batch of runs in lockstep (``mujoco.rollout`` over the batch between the operator's
50 ms decisions, or the runs' own ``MjData`` stepped by threads) over today's independent runs,
one after another in each worker of the process pool? A worker is one core, so the figure is
steps per CPU-second of this process (the CPU clock counts every thread; on a shared machine
wall-clock figures vary by a factor of two: they are printed for information only).

Each mode builds the same N runs afresh (``--seeds``, the compiled firmware, settled as
``simulate`` settles them: untimed) and steps each through the same ``--seconds`` of its path;
the modes run in an order rotated every repeat, after an untimed warm-up:

- sequential: the runner's own loop (``rover_sim.runner``'s compiled loop: the operator's
  decision, one ``mj_step`` call per decision, the firmware's record of every control period),
  run after run: what each worker does today. The operator's CPU time is read as it runs.
- bare: the same ``mj_step`` calls with the recorded decisions written in, nothing else: the
  ceiling of any batching (an operator that costs nothing, vectorised or not).
- rollout/k: lockstep with ``mujoco.rollout`` (``nthread`` k; per-run models, k scratch
  ``MjData``), one rollout of the batch per decision with the recorded decisions written into
  each run's state (again a free operator). To carry a run's state to its next chunk, rollout
  must return the full state of every step (mjSTATE_FULLPHYSICS: 60771 numbers here, the
  soil's rut grid included, 486 kB; writing it into a 50-step buffer costs about 150 us a
  step, against about 30 us for the step), and it returns no warm start, so every chunk after
  the first starts the solver cold.
- threads/k: lockstep closed loop: the runs' operators in turn, then each run's chunk stepped on
  its own ``MjData`` by k threads calling libmujoco's ``mj_step`` through ctypes (which releases
  the GIL; the bindings' ``mj_step`` holds it, so Python threads over it never overlap).
- own-rollout/2: threads/2 with each run's chunk a ``mujoco.rollout`` of that one run on its own
  ``MjData`` from its state and warm start, nothing recorded (rollout releases the GIL).

Every mode's final state (mjSTATE_FULLPHYSICS: time, qpos, qvel, both plugins' states) is
compared with the sequential one's bit for bit, and the lockstep closed loops' firmware records
(the log's snapshots) too. Why rollout of a batch cannot match (``tests/test_batch_rollout.py``
holds both causes): it runs the batch on k shared ``MjData``, and each plugin instance builds
its per-data configuration (the soil's surface, the firmware's encoder phases) from the model
its ``MjData`` was made with, not the run's; and the cold warm starts.

Measured (2026-12-20, this 2-core machine shared with other agents, load 1.4-3.8, ``nice``;
4 winding runs at 400 mm/s, PID, seeds 1-4, 4 s each: 16000 steps a mode; ``--repeat 7``),
steps per CPU-second and the median (range) of the per-repeat ratio to sequential:
sequential 34269, 1.000; bare 36114, 1.047 (0.939-1.074); rollout/1 9095, 0.270
(0.227-0.308), final states differ; rollout/2 13280, 0.392 (0.264-0.415), differ; threads/1
32494, 0.931 (0.860-0.973); threads/2 33186, 0.953 (0.697-0.990); own-rollout/2 30227, 0.922
(0.826-0.937); the last three bit-identical. The operator took 0.026 of sequential's CPU, so
the ceiling of any batching is 1.027 of sequential per core. (A 6-repeat run at load 2: 0.218,
0.383, 0.859, 0.787 for rollout/1, rollout/2, threads/1, threads/2; operator share 0.032.)

Decision: lockstep batches are not kept, nothing is wired into the runner or the sweeps. The
loop already spends about 0.97 of its CPU inside its own ``mj_step`` calls (a whole run,
its derivation included, 0.95-0.96: ``benchmarks/closed_loop.py``), so even an operator
vectorised to nothing could win 3 % per core, not the 10 % that would pay for a second way of
running; the lockstep that stays bit-identical loses 5-8 % (14-21 % at the higher load) to its
per-chunk switching and ctypes calls, and ``mujoco.rollout`` over the batch loses 60-75 % to
its every-step state copies and is not the runs (another seed's soil and encoders, cold warm
starts). The process pool of independent runs stays the way to use both cores.

    python benchmarks/batch_rollout.py [--seeds 1 2 3 4] [--seconds 4] [--repeat 5]
                                       [--path winding] [--speed 400] [--controller pid]
"""

from __future__ import annotations

import argparse
import ctypes
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a plain checkout

import mujoco  # noqa: E402
import mujoco.rollout  # noqa: E402
import numpy as np  # noqa: E402

from rover_sim.config import RunConfig  # noqa: E402
from rover_sim.episode import Episode  # noqa: E402
from rover_sim.firmware.attach import Firmware  # noqa: E402
from rover_sim.model import wheel_plant  # noqa: E402
from rover_sim.runner import _Loop, design_gains  # noqa: E402

FULL = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
#: Where plugin_state starts in an mjSTATE_FULLPHYSICS vector: after time, qpos, qvel, act and
#: history (MuJoCo's order of mjtState's bits).
_HEAD = ("nq", "nv", "na", "nhistory")


@dataclass
class Run:
    """One run ready to drive: its episode (compiled firmware, settled), the host's view of the
    firmware, and the runner's loop (the operator and the record)."""

    episode: Episode
    firmware: Firmware
    loop: _Loop

    @property
    def model(self) -> mujoco.MjModel:
        return self.episode.physics.model

    @property
    def data(self) -> mujoco.MjData:
        return self.episode.physics.data

    def full_state(self) -> np.ndarray:
        """(nstate,) mjSTATE_FULLPHYSICS of the run's data now."""
        out = np.empty(mujoco.mj_stateSize(self.model, FULL))
        mujoco.mj_getState(self.model, self.data, out, FULL)
        return out

    def command_slots(self) -> slice:
        """Where the firmware's commanded wheel rates sit in a FULLPHYSICS vector."""
        head = 1 + sum(int(getattr(self.model, name, 0)) for name in _HEAD)
        start = head + int(self.model.plugin_stateadr[self.firmware.instance]) \
            + self.firmware.layout["command"]
        return slice(start, start + self.firmware.sizes["n"])


def prepare(config: RunConfig, seeds: list[int]) -> list[Run]:
    """The runs of ``config`` with each seed, built and settled as ``simulate`` does with the
    compiled firmware (untimed by the callers)."""
    runs = []
    for seed in seeds:
        c = config.with_overrides({"seed": seed})
        episode = Episode.build(c)
        plant = wheel_plant(episode.physics.model)
        firmware = episode.install_firmware(design_gains(c, plant), plant)
        start = episode.settle(None)
        runs.append(Run(episode, firmware, _Loop(episode, start)))
    return runs


def chunk_steps(config: RunConfig) -> int:
    """Physics steps between two operator decisions (50 at 1 ms, 100 Hz, 20 Hz)."""
    return config.control_steps_per_operator * config.physics_steps_per_control


def sequential(runs: list[Run], decisions: int) -> tuple[np.ndarray, float]:
    """Each run in turn through ``decisions`` operator decisions, as the runner's compiled loop
    steps it; returns the decisions (n_runs, decisions, n_wheels), rad/s, and the CPU seconds
    spent in the operator's decisions (two clock reads each)."""
    every = runs[0].loop.operator_every
    n = chunk_steps(runs[0].episode.config)
    out = np.zeros((len(runs), decisions, runs[0].firmware.sizes["n"]))
    operator_s = 0.0
    for j, run in enumerate(runs):
        with run.firmware.recording(run.loop.snapshots[1:]):
            for i in range(decisions):
                t0 = time.process_time()
                run.firmware.command[:], _ = run.loop.decide(i * every)
                operator_s += time.process_time() - t0
                run.episode.physics.advance(n)
                out[j, i] = run.firmware.command
    return out, operator_s


def bare(runs: list[Run], commands: np.ndarray) -> None:
    """The same ``mj_step`` calls with the recorded decisions, run after run."""
    n = chunk_steps(runs[0].episode.config)
    for run, decided in zip(runs, commands, strict=True):
        for command in decided:
            run.firmware.command[:] = command
            mujoco.mj_step(run.model, run.data, n)


def rollout(runs: list[Run], commands: np.ndarray, nthread: int) -> np.ndarray:
    """The batch in lockstep through ``mujoco.rollout``, one rollout per decision with the
    recorded decisions; returns the final states (n_runs, nstate)."""
    n = chunk_steps(runs[0].episode.config)
    models = [run.model for run in runs]
    scratch = [mujoco.MjData(models[j % len(runs)]) for j in range(max(nthread, 1))]
    states = np.stack([run.full_state() for run in runs])
    warm = np.stack([run.data.qacc_warmstart for run in runs])
    out = np.empty((len(runs), n, states.shape[1]))  # the API's every-step state, reused
    slots = [run.command_slots() for run in runs]
    with mujoco.rollout.Rollout(nthread=nthread) as pool:
        for i in range(commands.shape[1]):
            for j, at in enumerate(slots):
                states[j, at] = commands[j, i]
            pool.rollout(models, scratch, states, nstep=n, state=out,
                         initial_warmstart=warm if i == 0 else None)
            states = out[:, -1].copy()
    return states


def ctypes_stepper(n: int) -> Callable[[Run], None]:
    """``n`` steps of a run by libmujoco's ``mj_step(m, d)`` through ctypes, which releases the
    GIL: the library the bindings loaded (the plugins are registered in it)."""
    path = Path(mujoco.__file__).parent / f"libmujoco.so.{mujoco.__version__}"
    if not path.exists():
        raise SystemExit(f"batch_rollout: no {path.name} beside the mujoco package (Linux only)")
    step = ctypes.CDLL(str(path)).mj_step
    step.argtypes, step.restype = [ctypes.c_void_p, ctypes.c_void_p], None

    def advance(run: Run) -> None:
        m, d = run.model._address, run.data._address
        for _ in range(n):
            step(m, d)

    return advance


def rollout_stepper(n: int) -> Callable[[Run], None]:
    """``n`` steps of a run by ``mujoco.rollout`` (it releases the GIL) on the run's own
    MjData, from its state and warm start, nothing recorded (the state stays in the data)."""
    def advance(run: Run) -> None:
        mujoco.rollout.rollout([run.model], [run.data], run.full_state()[None], nstep=n,
                               initial_warmstart=run.data.qacc_warmstart[None].copy(),
                               skip_checks=True)

    return advance


def threads(runs: list[Run], decisions: int, nthread: int, via: str = "threads") -> None:
    """The closed loop in lockstep: per decision every run's operator, then every run's chunk
    on its own MjData by ``nthread`` threads, stepping ``via`` ctypes ("threads") or a rollout
    of the one run ("own-rollout")."""
    every, n = runs[0].loop.operator_every, chunk_steps(runs[0].episode.config)
    advance = (rollout_stepper if via == "own-rollout" else ctypes_stepper)(n)
    with ExitStack() as stack, ThreadPoolExecutor(nthread) as pool:
        for run in runs:
            stack.enter_context(run.firmware.recording(run.loop.snapshots[1:]))
        for i in range(decisions):
            for run in runs:
                run.firmware.command[:], _ = run.loop.decide(i * every)
            list(pool.map(advance, runs))


MODES = ("sequential", "bare", "rollout/1", "rollout/2", "threads/1", "threads/2",
         "own-rollout/2")


@dataclass
class Timing:
    """One mode's figures in one repeat: CPU and wall seconds, bit-identical to the reference;
    the operator's CPU seconds (sequential only)."""

    cpu_s: float
    wall_s: float
    identical: bool
    operator_s: float = 0.0


@dataclass
class Reference:
    """The sequential runs' decisions, final states and firmware records (``sequential``)."""

    commands: np.ndarray
    finals: list[np.ndarray]
    snapshots: list[np.ndarray]

    @classmethod
    def take(cls, config: RunConfig, seeds: list[int], decisions: int) -> Reference:
        runs = prepare(config, seeds)
        commands, _ = sequential(runs, decisions)
        return cls(commands, [r.full_state() for r in runs],
                   [r.loop.snapshots.copy() for r in runs])

    def matches(self, runs: list[Run], finals: list[np.ndarray], records: bool) -> bool:
        """The final states equal bit for bit (and the firmware records, if ``records``)."""
        same = all(np.array_equal(a, b) for a, b in zip(finals, self.finals, strict=True))
        if records:
            same &= all(np.array_equal(r.loop.snapshots, s)
                        for r, s in zip(runs, self.snapshots, strict=True))
        return same


def time_mode(mode: str, config: RunConfig, seeds: list[int], reference: Reference) -> Timing:
    """One mode on freshly built runs (the build untimed), checked against ``reference``."""
    runs = prepare(config, seeds)
    decisions, (kind, _, k) = reference.commands.shape[1], mode.partition("/")
    operator_s, finals = 0.0, None
    cpu0, wall0 = time.process_time(), time.perf_counter()
    if kind == "sequential":
        _, operator_s = sequential(runs, decisions)
    elif kind == "bare":
        bare(runs, reference.commands)
    elif kind == "rollout":
        finals = list(rollout(runs, reference.commands, int(k)))
    else:
        threads(runs, decisions, int(k), via=kind)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    finals = [r.full_state() for r in runs] if finals is None else finals
    same = reference.matches(runs, finals, records=kind not in ("bare", "rollout"))
    return Timing(cpu, wall, same, operator_s)


def one_repeat(config: RunConfig, seeds: list[int], reference: Reference, i: int
               ) -> dict[str, Timing]:
    """Every mode once, in an order rotated by ``i`` (no mode always first after a build)."""
    order = MODES[i % len(MODES):] + MODES[:i % len(MODES)]
    out = {mode: time_mode(mode, config, seeds, reference) for mode in order}
    return {mode: out[mode] for mode in MODES}


def summary(repeats: list[dict[str, Timing]], steps: int) -> list[str]:
    """One line a mode: median steps per CPU-second and wall second, the median (and range)
    of its per-repeat ratio to sequential per CPU-second, bit-identity in every repeat."""
    lines = []
    for mode in repeats[0]:
        cpu = np.array([r[mode].cpu_s for r in repeats])
        wall = np.array([r[mode].wall_s for r in repeats])
        ratio = np.array([r["sequential"].cpu_s for r in repeats]) / cpu
        same = all(r[mode].identical for r in repeats)
        lines.append(f"{mode:>13}: {steps / np.median(cpu):7.0f} steps per CPU-s, "
                     f"{steps / np.median(wall):7.0f} per wall-s; per core against sequential "
                     f"{np.median(ratio):.3f} ({ratio.min():.3f}-{ratio.max():.3f}); final "
                     f"state {'bit-identical' if same else 'DIFFERS'}")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    p.add_argument("--seconds", type=float, default=4.0, help="simulated time a run, s")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--path", default="winding")
    p.add_argument("--speed", type=float, default=400.0)
    p.add_argument("--controller", default="pid")
    args = p.parse_args()
    config = RunConfig(path=args.path, speed_mm_s=args.speed, controller=args.controller,
                       firmware="compiled")
    decisions = max(1, int(round(args.seconds * config.control_rate_hz
                                 / config.control_steps_per_operator)))
    steps = len(args.seeds) * decisions * chunk_steps(config)
    warm_up = Reference.take(config, args.seeds[:1], 2)  # untimed: lazy imports, pools, caches
    one_repeat(config, args.seeds[:1], warm_up, 0)
    reference = Reference.take(config, args.seeds, decisions)
    repeats = []
    for i in range(args.repeat):
        repeats.append(one_repeat(config, args.seeds, reference, i))
        cpu = {mode: f"{t.cpu_s:.3f}" for mode, t in repeats[-1].items()}
        print(f"repeat {i + 1}: CPU s {cpu}", flush=True)
    print(f"{len(args.seeds)} runs x {decisions} decisions x {chunk_steps(config)} steps "
          f"({steps} physics steps a mode), {args.path} {args.speed:g} mm/s {args.controller}:")
    print("\n".join(summary(repeats, steps)))
    share = np.median([r["sequential"].operator_s / r["sequential"].cpu_s for r in repeats])
    print(f"the operator's share of sequential's CPU {share:.3f}: the ceiling of any batching, "
          f"an operator that costs nothing, is {1.0 / (1.0 - share):.3f} of sequential per core")
    kept = [m for m in repeats[0] if m not in ("sequential", "bare")
            and all(r[m].identical for r in repeats)]
    best = max((np.median([r["sequential"].cpu_s / r[m].cpu_s for r in repeats]), m)
               for m in kept) if kept else (0.0, "none")
    print(f"best bit-identical lockstep per core: {best[1]} at {best[0]:.3f} of sequential "
          f"(worth keeping above 1.10): {'WINS' if best[0] > 1.10 else 'does not pay'}")


if __name__ == "__main__":
    main()
