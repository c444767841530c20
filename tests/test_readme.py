"""The README stays true: its Python example runs, and its seed-1 numbers are what the code gives.

The numbers block (between ``<!-- reproduce seed 1`` and ``<!-- /reproduce seed 1 -->``) holds
Table II per robot and controller and the verdicts of claims 1-5. Checking it means the whole
seed-1 reproduction of both robots (about a minute on 2 cores): it runs with
ROVER_SIM_TEST_FULL=1, as ``.ci/run`` sets, and is skipped otherwise. Claim 6, the cost, is a
timing: the README states it as measured and no test times it.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
FULL = os.environ.get("ROVER_SIM_TEST_FULL") == "1"
ROBOTS = ("pioneer-at", "rocker-bogie")
RULE_COLUMNS = ("baseline", "fewest", "er1", "er2", "gyro-heading")
CONTROLLERS = {"PID": "pid", "CCC": "ccc"}


def readme_text() -> str:
    return README.read_text(encoding="utf-8")


def numbers_block(text: str) -> str:
    match = re.search(r"<!-- reproduce seed 1.*?-->\n(.*?)<!-- /reproduce seed 1 -->", text, re.S)
    assert match, "README.md has no seed-1 numbers block"
    return match.group(1)


def table2_of(block: str) -> dict[tuple[str, str], dict[str, int]]:
    """{(robot, controller): {rule: mm}} from the block's rows ``| robot, PID | 463 | ... |``."""
    table = {}
    for robot in ROBOTS:
        for label, controller in CONTROLLERS.items():
            row = re.search(rf"^\| {robot}, {label} \|(.*)\|$", block, re.M)
            assert row, f"no Table II row for {robot}, {label}"
            cells = [c.strip() for c in row.group(1).split("|")]
            table[robot, controller] = dict(zip(RULE_COLUMNS, map(int, cells), strict=True))
    return table


def claims_of(block: str) -> dict[str, dict[int, bool]]:
    """{robot: {claim id: holds}} from the rows ``| 1. ... | fails | holds |``."""
    verdicts: dict[str, dict[int, bool]] = {robot: {} for robot in ROBOTS}
    for row in re.finditer(r"^\| (\d)\. [^|]*\|(.*)\|$", block, re.M):
        words = [c.strip() for c in row.group(2).split("|")]
        for robot, word in zip(ROBOTS, words, strict=True):
            assert word in ("holds", "fails"), f"claim {row.group(1)}: {word!r}"
            verdicts[robot][int(row.group(1))] = word == "holds"
    return verdicts


def test_numbers_block_names_every_robot_controller_and_claim():
    block = numbers_block(readme_text())
    assert set(table2_of(block)) == {(r, c) for r in ROBOTS for c in CONTROLLERS.values()}
    assert all(sorted(v) == [1, 2, 3, 4, 5] for v in claims_of(block).values())


def test_python_example_runs_and_prints_every_rule(tmp_path):
    code = re.search(r"## Python API.*?```python\n(.*?)```", readme_text(), re.S).group(1)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    rules = [line.split()[0] for line in lines if " mm   Y " in line]
    assert rules == ["baseline", "fewest", "er1", "er2", "gyro-heading"]
    assert (tmp_path / "runs" / "w200" / "log.csv").is_file()
    assert lines[-1].startswith("mean slip of lf: ")


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory) -> dict[str, dict]:
    if not FULL:
        pytest.skip("runs the seed-1 reproduction of both robots (~1 min): set "
                    "ROVER_SIM_TEST_FULL=1 (.ci/run does)")
    out = tmp_path_factory.mktemp("readme") / "both"
    subprocess.run(["rover-sim", "reproduce", "--seed", "1", "--robot", ",".join(ROBOTS),
                    "--out", str(out), "--quiet"], check=True, timeout=1800,
                   stdout=subprocess.DEVNULL)
    return {robot: json.loads((out / robot / "results.json").read_text()) for robot in ROBOTS}


def test_table2_is_the_reproductions(reproduction):
    for (robot, controller), row in table2_of(numbers_block(readme_text())).items():
        got = reproduction[robot]["table2"][controller]["rms_mm"]
        for rule, mm in row.items():
            assert abs(got[rule] - mm) <= 1.0, (robot, controller, rule, got[rule], mm)


def test_claims_are_the_reproductions(reproduction):
    for robot, verdicts in claims_of(numbers_block(readme_text())).items():
        got = {c["id"]: c["holds"] for c in reproduction[robot]["claims"]}
        assert {i: got[i] for i in verdicts} == verdicts, robot
