"""What ``benchmarks/batch_rollout.py``'s decision rests on, on two short winding runs with the
soil and the compiled firmware plugins (seeds 1 and 2, 10 operator decisions: 500 steps each):

- the runs stepped in lockstep on their own ``MjData`` by two threads (libmujoco's ``mj_step``
  through ctypes) end in the sequential runs' final states and firmware records, bit for bit;
- one run stepped by ``mujoco.rollout`` chunk after chunk on its own ``MjData`` with its warm
  start carried ends in the same state bit for bit; but not on an ``MjData`` made from the
  other seed's model (the plugins build their per-data configuration, the soil's surface and
  the encoders' phases, from the data's model), nor with the warm start left to rollout (it
  starts every chunk cold): so a rollout of a batch over shared ``MjData`` is not the runs.
"""

from __future__ import annotations

import subprocess
import sys

import mujoco
import mujoco.rollout
import numpy as np
import pytest

from conftest import ROOT
from rover_sim.config import RunConfig

sys.path.insert(0, str(ROOT / "benchmarks"))
import batch_rollout  # noqa: E402  (a benchmark script, not a package)

CONFIG = RunConfig(path="winding", speed_mm_s=400.0, controller="pid", firmware="compiled")
SEEDS = [1, 2]
DECISIONS = 10


@pytest.fixture(scope="module")
def reference() -> batch_rollout.Reference:
    return batch_rollout.Reference.take(CONFIG, SEEDS, DECISIONS)


def test_lockstep_threads_are_the_sequential_runs_bit_for_bit(reference):
    runs = batch_rollout.prepare(CONFIG, SEEDS)
    batch_rollout.threads(runs, DECISIONS, nthread=2)
    assert reference.matches(runs, [r.full_state() for r in runs], records=True)
    last = DECISIONS * CONFIG.control_steps_per_operator  # the record's last period, written
    assert all(s[last].any() and not s[last + 1].any() for s in reference.snapshots)


def _rollout_one(run: batch_rollout.Run, commands: np.ndarray, data: mujoco.MjData,
                 carry_warm_start: bool) -> np.ndarray:
    """The run stepped chunk by chunk by mujoco.rollout on ``data``, the decisions written into
    the firmware's command slots of its state; the final state."""
    n, at = batch_rollout.chunk_steps(CONFIG), run.command_slots()
    state, warm = run.full_state()[None], run.data.qacc_warmstart[None].copy()
    for command in commands:
        state[0, at] = command
        out, _ = mujoco.rollout.rollout(run.model, data, state, nstep=n,
                                        initial_warmstart=warm if carry_warm_start else None)
        state, warm = out[:, -1].copy(), data.qacc_warmstart[None].copy()
    return state[0]


@pytest.mark.parametrize(("data_of", "carry", "same"), [
    ("own", True, True), ("other seed's", True, False), ("own", False, False)])
def test_rollout_is_the_run_only_on_its_own_data_with_its_warm_start(reference, data_of,
                                                                     carry, same):
    runs = batch_rollout.prepare(CONFIG, SEEDS)
    model = runs[1].model if data_of == "own" else runs[0].model
    final = _rollout_one(runs[1], reference.commands[1], mujoco.MjData(model), carry)
    assert np.array_equal(final, reference.finals[1]) is same


def test_the_benchmark_runs_and_prints_its_decision():
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "batch_rollout.py"),
                           "--seeds", "1", "2", "--seconds", "0.5", "--repeat", "1"],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = {line.split(":")[0].strip(): line for line in done.stdout.splitlines()}
    assert "bit-identical" in lines["threads/2"] and "DIFFERS" in lines["rollout/2"], done.stdout
    assert "best bit-identical lockstep per core" in done.stdout, done.stdout
