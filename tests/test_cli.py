"""The command-line front end: help, a bad subcommand, an unreachable cluster."""

import json
import subprocess
import sys


def test_help_lists_subcommands():
    out = subprocess.run(
        [sys.executable, "-m", "cli", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    for name in ("run", "odometry", "reproduce", "sweep", "view"):
        assert name in out.stdout


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_unknown_subcommand_is_one_line_exit_2():
    out = _cli("fly")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "invalid choice: 'fly'" in lines[0], out.stderr


def test_unreachable_ray_address_is_one_line_and_nothing_is_written(tmp_path):
    from pathlib import Path

    spec = Path(__file__).resolve().parents[1] / "experiments" / "specs" / "minimal.toml"
    out = _cli("sweep", str(spec), "--out", str(tmp_path / "s"), "--executor", "ray",
               "--address", "127.0.0.1:1")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot reach Ray at '127.0.0.1:1'" in lines[0], out.stderr
    assert not (tmp_path / "s").exists()


def flag_words_raised(source: str) -> list[tuple[int, str]]:
    """The (line, string) of every string constant in a ``raise`` of ``source`` that holds a
    command-line flag (``--word``)."""
    import ast
    import re

    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Raise) or node.exc is None:
            continue
        for const in ast.walk(node.exc):
            if isinstance(const, ast.Constant) and isinstance(const.value, str) and \
                    re.search(r"(^|[\s(`'])--[a-z]", const.value):
                found.append((node.lineno, const.value))
    return found


def test_the_library_raises_no_flag_words():
    """The library's errors (odometry/, rover_sim/, experiments/) name paths and reasons, never
    a command-line flag: cli/ adds those."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    found = [f"{path.relative_to(root)}:{line}: {text}"
             for layer in ("odometry", "rover_sim", "experiments")
             for path in sorted((root / layer).rglob("*.py"))
             for line, text in flag_words_raised(path.read_text())]
    assert found == []


def test_the_checker_of_flag_words_sees_them():
    source = ('def f(x):\n    raise ValueError(f"{x} exists; use --force")\n'
              'def g(x):\n    raise ValueError(f"{x} exists; use force=True")\n'
              'def h(x):\n    print("--force")\n')
    assert flag_words_raised(source) == [(2, " exists; use --force")]


def test_output_errors_are_said_with_the_option_that_gave_the_path(tmp_path):
    """cli.main.flag_words: the option whose value is the error's path, and --force where the
    command has one; a path no option gave is named alone."""
    import argparse

    from cli import run, wheel_rig
    from cli.main import flag_words
    from rover_sim.errors import OutputExistsError, OutputNotOursError

    parser = argparse.ArgumentParser()
    run.add_arguments(parser)
    out = tmp_path / "runs" / "a"
    args = parser.parse_args(["--path", "straight", "--speed", "200", "--out", str(out),
                              "--rerun", str(tmp_path / "a.rrd")])
    args._parser = parser
    assert flag_words(OutputExistsError(out, "already holds files"), args) == (
        f"--out {out} already holds files; choose a new one, or --force to replace it")
    assert flag_words(OutputNotOursError(tmp_path / "a.rrd", "is a FIFO (named pipe)"), args) == (
        f"--rerun {tmp_path / 'a.rrd'} is a FIFO (named pipe); not replaced, even with --force")
    other = tmp_path / "elsewhere"
    assert flag_words(OutputNotOursError(other, "is a socket"), args) == (
        f"{other} is a socket; not replaced, even with --force")
    rig = argparse.ArgumentParser()
    wheel_rig.add_arguments(rig)
    args = rig.parse_args(["--load-n", "64", "--slip", "0,1", "--out", str(out)])
    args._parser = rig
    assert flag_words(OutputExistsError(out, "already holds files"), args).startswith(
        f"--out {out} already holds files")
    bare = argparse.ArgumentParser()
    bare.add_argument("--out")
    args = bare.parse_args(["--out", str(out)])
    args._parser = bare
    assert flag_words(OutputExistsError(out, "exists"), args) == (
        f"--out {out} exists; choose a new one")


def test_a_system_error_about_a_file_is_said_without_python_s_errno(tmp_path):
    """cli.main.os_words: ``--out NAME: File name too long``, not ``[Errno 36] ...: 'NAME'``."""
    import argparse
    import errno

    from cli.main import os_words

    parser = argparse.ArgumentParser()
    parser.add_argument("--out")
    args = parser.parse_args(["--out", "a" * 300])
    args._parser = parser
    long = OSError(errno.ENAMETOOLONG, "File name too long", "a" * 300)
    assert os_words(long, args) == f"--out {'a' * 300}: File name too long"
    missing = FileNotFoundError(errno.ENOENT, "No such file or directory", "run/log.csv")
    assert os_words(missing, args) == "run/log.csv: No such file or directory"
    assert os_words(OSError("the viewer failed"), args) == "the viewer failed"
    assert os_words(ValueError("bad"), args) == "bad"


def test_a_run_directory_without_its_log_is_one_line(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    from rover_sim.run_files import RUN_NUMBERS

    (run / "run.json").write_text(json.dumps({"config": {}, **dict.fromkeys(RUN_NUMBERS, 1.0)}))
    out = _cli("plot", str(run))
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        f"rover-sim plot: error: {run} has no log.csv: not a complete run directory"]


def test_output_errors_survive_pickling_whole():
    """An error raised in a worker process (a sweep's, a reproduction's) reaches the parent
    with its path, reason and remedy."""
    import pickle
    from pathlib import Path

    from rover_sim.errors import OutputError, OutputExistsError

    for error in (OutputExistsError(Path("runs/a"), "already holds files"),
                  OutputError("out", "is the current directory", remedy="choose a new one")):
        back = pickle.loads(pickle.dumps(error))
        assert type(back) is type(error) and str(back) == str(error)
        assert (back.path, back.reason, back.remedy) == (error.path, error.reason, error.remedy)
        assert back.describe("--out x", "--force") == error.describe("--out x", "--force")


def test_an_unknown_choice_lists_the_names_a_user_types():
    """argparse's "invalid choice" line lists the choices by repr: the enums' (PathName,
    ControllerName, Steering) once read <PathName.STRAIGHT: 'straight'>."""
    fast = ["--speed", "100", "--out", "unused"]
    cases = [
        (["run", "--path", "curvy", *fast], "argument --path: invalid choice: 'curvy' (choose "
         "from 'straight', 'winding')"),
        (["run", "--path", "straight", "--controller", "mpc", *fast], "argument --controller: "
         "invalid choice: 'mpc' (choose from 'pid', 'ccc', 'p2os')"),
        (["run", "--path", "straight", "--steering", "tank", *fast], "argument --steering: "
         "invalid choice: 'tank' (choose from 'skid', 'ackermann')"),
        (["reproduce", "--steering", "tank"], "argument --steering: invalid choice: 'tank' "
         "(choose from 'skid', 'ackermann')"),
    ]
    for args, words in cases:
        out = _cli(*args)
        assert out.returncode == 2, out.stderr
        assert out.stderr.strip().splitlines() == [
            f"rover-sim {args[0]}: error: {words} (see --help)"]


def test_the_help_says_what_the_reproduction_writes_and_takes():
    """`rover-sim reproduce --help` lists every figure experiments/figures.py writes (it
    missed mechanism_slip_detection.png); `rover-sim --help` gives the README's time for a
    reproduction (it said about a minute, the README about 15 s)."""
    import re
    from pathlib import Path

    from cli import main, reproduce

    root = Path(__file__).resolve().parents[1]
    figures = set(re.findall(r'"([a-z0-9_]+\.png)"', (root / "experiments" / "figures.py")
                             .read_text()))
    assert len(figures) == 9
    assert sorted(f for f in figures if f not in " ".join(reproduce.__doc__.split())) == []
    readme = re.search(r"rover-sim reproduce +# the paper, (about \d+ s on 2 cores)",
                       (root / "README.md").read_text())
    assert readme is not None and f"(the paper, {readme[1]})" in main.DESCRIPTION


def test_an_empty_name_is_said_as_such(tmp_path):
    """`rover-sim odometry "$LOG"` with LOG unset said ": no such file"; a sweep's empty spec
    ": cannot read the spec (Is a directory)", its empty --out "--out  is not empty"."""
    spec = tmp_path / "spec.toml"
    spec.write_text("[grid]\nseed = [1]\n")
    cases = [
        (["odometry", "", "--rule", "er1", "--metres-per-count", "7e-5", "--track-width", "0.4"],
         "rover-sim odometry: error: LOG is an empty name: give the log's path"),
        (["sweep", "", "--out", str(tmp_path / "s")],
         "rover-sim sweep: error: SPEC.toml is an empty name: give the spec's path"),
        (["sweep", str(spec), "--out", ""],
         "rover-sim sweep: error: --out is an empty name: give the output directory's path"),
    ]
    for args, line in cases:
        out = _cli(*args)
        assert out.returncode == 2, out.stderr
        assert out.stderr.splitlines() == [line]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]


def test_force_without_the_output_it_lets_replace_is_refused(tmp_path):
    """`view DIR --force` opened the old DIR/recording.rrd (nothing was rebuilt) and
    `wheel-rig --slip 0.1 --force` ignored it; both exited 0."""
    run = tmp_path / "run"
    run.mkdir()
    cases = [
        (["view", str(run), "--force"], "rover-sim view: error: --force: only with --save "
         f"FILE.rrd (it lets --save replace one); to rebuild {run / 'recording.rrd'}, remove it"),
        (["wheel-rig", "--load-n", "64", "--slip", "0.1", "--force", "--json"],
         "rover-sim wheel-rig: error: --force: only with --out DIR (it lets a list's curves "
         "replace an earlier one's)"),
    ]
    for args, line in cases:
        out = _cli(*args)
        assert out.returncode == 2, out.stderr
        assert out.stderr.splitlines() == [line] and out.stdout == ""
    assert list(run.iterdir()) == []
