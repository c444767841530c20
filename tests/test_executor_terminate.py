"""LocalExecutor.terminate ends a pool whose worker died half-way through sending its result.

A worker ended (SIGTERM, as an interrupted study or sweep ends them) while it wrote its result
leaves part of a message in the results pipe; the pool's manager thread then waits for the rest
forever, and with it ``shutdown`` and the interpreter's exit (1 SIGTERM'd calibration study in
40 hung so). Here the worker writes half a message itself and waits to be ended: the
script must end, in a child process with a time limit, so that a hang fails the test.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent('''
    import gc, os, struct, sys, time
    from multiprocessing.queues import SimpleQueue

    def half_a_result(flag):
        """Write the head of a 1000-byte message and 10 of its bytes into the results pipe,
        then wait to be ended."""
        (results,) = [o for o in gc.get_objects() if isinstance(o, SimpleQueue)]
        os.write(results._writer.fileno(), struct.pack("!i", 1000) + b"x" * 10)
        open(flag, "w").close()
        time.sleep(600)

    if __name__ == "__main__":
        sys.path.insert(0, sys.argv[1])
        from experiments.executors import LocalExecutor

        executor = LocalExecutor(1)
        executor.submit(half_a_result, sys.argv[2])
        while not os.path.exists(sys.argv[2]):
            time.sleep(0.05)
        time.sleep(0.5)  # the manager thread reads the head and waits for the rest
        executor.terminate()
        print("terminated")
''')


def test_terminate_ends_a_pool_left_with_half_a_result(tmp_path):
    script = tmp_path / "half_a_result.py"
    script.write_text(SCRIPT)
    done = subprocess.run([sys.executable, str(script), str(ROOT), str(tmp_path / "flag")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["terminated"]
