"""Nothing a user owns is lost: ``--force`` replaces only what rover-sim wrote (its manifest, a
Rerun recording's header), an output that cannot be replaced is refused before the work, the
final rename leaves nothing behind when it fails, and a killed reproduction resumes from its
visible ``DIR.partial/``."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, rover_sim
from rover_sim import atomic
from rover_sim.atomic import MANIFEST, atomic_directory, is_recording, not_ours
from rover_sim.errors import OutputExistsError, OutputNotOursError, OutputNotWritableError
from rover_sim.run_files import check_out_dir, check_recording

FAST = ["--path", "straight", "--speed", "1500", "--seed", "2"]


def _run(*args) -> subprocess.CompletedProcess:
    return rover_sim("run", *FAST, *args)


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative path -> bytes)."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def _output(where: Path, files: dict[str, str]) -> Path:
    """An output directory written as rover-sim writes one (atomic_directory, manifest)."""
    with atomic_directory(where) as tmp:
        for rel, text in files.items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp / rel).write_text(text)
    return where


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """A real run directory with a recording inside, and a recording beside it."""
    base = tmp_path_factory.mktemp("recorded")
    result = _run("--out", base / "run", "--rerun", base / "beside.rrd", "--quiet")
    assert result.returncode == 0, result.stderr
    return base


# --- the manifest -------------------------------------------------------------------------


def test_an_output_lists_every_file_it_holds(tmp_path):
    out = _output(tmp_path / "o", {"run.json": "{}", "runs/a/log.csv": "t\n0\n"})
    listed = json.loads((out / MANIFEST).read_text())
    assert listed["written_by"] == "rover-sim"
    assert set(listed["files"]) == {"run.json", "runs/a/log.csv"}
    assert listed["files"]["run.json"]["bytes"] == 2
    assert not_ours(out, "run.json") is None
    assert not list(tmp_path.glob(".*")), "nothing hidden left beside the output"


@pytest.mark.parametrize("spoil, words", [
    (lambda o: (o / "my_analysis.ipynb").write_text("{}"), "my_analysis.ipynb, which"),
    (lambda o: (o / "runs" / "a" / "notes.md").write_text("x"), "runs/a/notes.md, which"),
    (lambda o: (o / "empty_dir").mkdir(), "empty_dir, which"),
    (lambda o: (o / "link").symlink_to(o / "run.json"), "link, which"),
    (lambda o: (o / "run.json").write_text("[]"), "run.json, changed"),  # same size: the hash
    (lambda o: (o / "run.json").write_text("{  }"), "run.json, changed"),
    (lambda o: (o / MANIFEST).unlink(), "no rover-sim manifest.json"),
    (lambda o: (o / MANIFEST).write_text('{"hello": 1}'), "no rover-sim manifest.json"),
])
def test_anything_else_in_an_output_is_named(tmp_path, spoil, words):
    out = _output(tmp_path / "o", {"run.json": "{}", "runs/a/log.csv": "t\n0\n"})
    spoil(out)
    reason = not_ours(out, "run.json")
    assert reason is not None and words in reason, reason


def test_an_output_rover_sim_may_not_write_in_is_said_so(tmp_path, monkeypatch):
    """Not writable itself (a read-only archive of runs): it read "holds ./, a directory
    rover-sim may not empty"; a subdirectory keeps its words. os.access stands in for the
    permission bits, which root passes by."""
    import os

    out = _output(tmp_path / "o", {"run.json": "{}", "runs/a/log.csv": "t\n0\n"})
    denied = {str(out)}
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: str(p) not in denied and real(p, mode))
    assert not_ours(out, "run.json") == (
        "files, and rover-sim may not write in it (no write permission)")
    denied = {str(out / "runs")}
    assert not_ours(out, "run.json") == "runs/, a directory rover-sim may not empty"


def test_a_file_added_to_a_run_inside_a_reproduction_is_the_reproduction_s_too(tmp_path):
    """`rover-sim plot DIR/runs/NAME` recorded plot.png in the run's manifest only: the
    reproduction's manifest then saw runs/NAME/plot.png "which rover-sim did not write" and
    runs/NAME/manifest.json changed, so `reproduce --force` refused the reproduction."""
    from rover_sim.atomic import add_to_manifest, write_manifest

    outer = tmp_path / "user" / "reproduction"
    run = outer / "runs" / "a"
    run.mkdir(parents=True)
    (run / "run.json").write_text("{}")
    write_manifest(run)
    (outer / "results.json").write_text("{}")
    write_manifest(outer)
    (tmp_path / "user" / "notes.md").write_text("mine")  # a folder of the user's, no manifest
    (run / "plot.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    add_to_manifest(run, "plot.png")
    assert not_ours(run, "run.json") is None
    assert not_ours(outer, "results.json") is None
    listed = json.loads((outer / MANIFEST).read_text())["files"]
    assert sorted(listed) == ["results.json", "runs/a/manifest.json", "runs/a/plot.png",
                              "runs/a/run.json"]
    assert sorted(p.name for p in (tmp_path / "user").iterdir()) == ["notes.md", "reproduction"]
    alone = _output(tmp_path / "alone", {"run.json": "{}"})  # a run in no output: as before
    (alone / "plot.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    add_to_manifest(alone, "plot.png")
    assert not_ours(alone, "run.json") is None


def test_force_replaces_only_an_output_of_the_same_kind(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    reproduction = _output(tmp_path / "reproduction", {"results.json": "{}"})
    check_out_dir(reproduction, force=True, marker="results.json")  # an earlier reproduction
    with pytest.raises(ValueError, match="another kind"):
        check_out_dir(reproduction, force=True)  # not a run directory (no run.json)
    with pytest.raises(OutputExistsError, match="force=True") as caught:  # the library's word
        check_out_dir(reproduction, force=False, marker="results.json")
    assert caught.value.path == reproduction and caught.value.reason == "already holds files"
    assert "--" not in str(caught.value)


# --- run --force, the cases ---------------------------------------------------------


def test_force_keeps_a_run_directory_that_holds_a_notebook(recorded, tmp_path):
    out = tmp_path / "oldrun"
    shutil.copytree(recorded / "run", out)
    (out / "my_analysis.ipynb").write_text('{"cells": []}')
    before = _tree(out)
    result = _run("--out", out, "--force", "--quiet")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "my_analysis.ipynb" in result.stderr
    assert _tree(out) == before  # the notebook and the run, byte for byte


def test_force_keeps_a_directory_with_a_look_alike_run_json(tmp_path):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "run.json").write_text('{"hello": 1}')
    (out / "thesis.tex").write_text("years of work")
    before = _tree(out)
    result = _run("--out", out, "--force", "--quiet")
    assert result.returncode == 2 and "not a rover-sim output" in result.stderr
    assert "%" not in result.stderr  # refused before the simulation
    assert _tree(out) == before


def test_force_replaces_an_earlier_run_with_its_recording(recorded, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(recorded / "run", out)
    (out / "log.csv").unlink()  # a file the user removed is no loss
    result = _run("--out", out, "--force", "--quiet", "--set", "gyro.arw_deg_per_sqrt_h=0")
    assert result.returncode == 0, result.stderr
    assert json.loads((out / "run.json").read_text())["config"]["gyro"]["arw_deg_per_sqrt_h"] == 0
    assert not_ours(out, "run.json") is None and (out / "log.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # nothing hidden beside it


def test_a_real_recording_starts_with_the_header_checked(recorded):
    """The header is rerun-sdk's own (a recording the installed SDK wrote), not a guess."""
    for path in (recorded / "beside.rrd", recorded / "run" / "recording.rrd"):
        if path.exists():
            assert path.read_bytes()[:4] == b"RRF2" and is_recording(path)
    assert is_recording(recorded / "beside.rrd")


def test_force_never_replaces_a_file_that_is_not_a_recording(tmp_path):
    notes = tmp_path / "notes.rrd"
    notes.write_text("my notes, not a recording")
    result = _run("--out", tmp_path / "r", "--rerun", notes, "--force", "--quiet")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "not a Rerun recording" in result.stderr
    assert notes.read_text() == "my notes, not a recording"
    assert not (tmp_path / "r").exists()
    empty = tmp_path / "empty.rrd"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="not a Rerun recording"):
        check_recording(empty, force=True)


def test_force_replaces_a_recording(recorded, tmp_path):
    old = tmp_path / "old.rrd"
    shutil.copy(recorded / "beside.rrd", old)
    check_recording(old, force=True)  # a recording: may be replaced
    result = _run("--out", tmp_path / "r", "--rerun", old, "--force", "--quiet")
    assert result.returncode == 0, result.stderr
    assert is_recording(old) and (tmp_path / "r" / "run.json").is_file()


# --- replacing at the end ---------------------------------------------------------------------


def test_a_file_added_during_the_work_keeps_the_old_output(tmp_path):
    """The check before the work is made again when the old output is moved aside: a file saved
    into it meanwhile (a notebook's autosave) keeps the whole directory where it was."""
    out = _output(tmp_path / "run", {"run.json": '{"old": true}'})
    with pytest.raises(ValueError, match="late.ipynb, which rover-sim did not write"):
        with atomic_directory(out) as tmp:
            (tmp / "run.json").write_text('{"new": true}')
            (out / "late.ipynb").write_text("autosaved")
    assert _tree(out) == {"late.ipynb": b"autosaved", MANIFEST: (out / MANIFEST).read_bytes(),
                          "run.json": b'{"old": true}'}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("step", ["aside", "into place"])
def test_a_rename_that_fails_at_the_end_leaves_nothing_behind(tmp_path, monkeypatch, step):
    """os.rename failing as at a mount point (EBUSY): one OutputNotWritableError naming the
    output, the old output whole, and no empty ``.NAME.old.*`` nor temporary left."""
    out = _output(tmp_path / "run", {"run.json": '{"old": true}'})
    before = _tree(out)
    real = os.rename

    def busy(src, dst):
        new_into_place = Path(dst) == out and ".old." not in Path(src).name
        if (Path(src) == out) if step == "aside" else new_into_place:
            raise OSError(errno.EBUSY, os.strerror(errno.EBUSY), str(src))
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "rename", busy)
    with pytest.raises(OutputNotWritableError) as caught:
        with atomic_directory(out) as tmp:
            (tmp / "run.json").write_text('{"new": true}')
    message = str(caught.value)
    assert caught.value.path == out
    assert message.startswith(f"{out} cannot be") and "Device or resource busy" in message
    assert "\n" not in message
    assert _tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_mount_point_is_refused_before_the_work(tmp_path, monkeypatch):
    out = tmp_path / "mnt"
    out.mkdir()
    monkeypatch.setattr(atomic.os.path, "ismount", lambda p: Path(p) == out)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="is a mount point"):
        check_out_dir(out)
    with pytest.raises(ValueError, match="is a mount point"):
        check_out_dir(out, force=True, marker="results.json")


def test_a_symbolic_link_out_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    target = _output(tmp_path / "target", {"run.json": "{}"})
    (tmp_path / "link").symlink_to(target)
    with pytest.raises(ValueError, match="symbolic link"):
        check_out_dir(tmp_path / "link", force=True)


def _mount(kind: list[str], where: Path) -> bool:
    try:
        done = subprocess.run(["mount", *kind, str(where)], capture_output=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


@pytest.mark.parametrize("kind", ["tmpfs", "bind"])
def test_a_real_mount_point_is_refused_before_the_work(tmp_path, kind):
    """A real mount (a tmpfs; a bind mount, which os.path.ismount misses on one device), where
    the system lets this user mount; refused in one line before any simulation."""
    where = tmp_path / "mnt"
    where.mkdir()
    source = tmp_path / "source"
    source.mkdir()
    args = ["-t", "tmpfs", "none"] if kind == "tmpfs" else ["--bind", str(source)]
    if not _mount(args, where):
        pytest.skip("mount is not permitted here (needs root or CAP_SYS_ADMIN)")
    try:
        assert atomic.is_mount_point(where)
        for command in (["run", *FAST], ["reproduce", "--smoke"]):
            result = rover_sim(*command, "--out", where)
            assert result.returncode == 2, result.stderr
            assert result.stderr.count("\n") == 1 and "is a mount point" in result.stderr
            assert "%" not in result.stderr and "runs" not in result.stderr
            assert not any(where.iterdir())
    finally:
        subprocess.run(["umount", str(where)], check=True, timeout=30)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mnt", "source"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root renames and writes anywhere")
def test_an_out_in_a_directory_that_cannot_be_written_is_refused(tmp_path):
    parent = tmp_path / "locked"
    _output(parent / "run", {"run.json": "{}"})
    parent.chmod(0o555)
    try:
        result = _run("--out", parent / "run", "--force", "--quiet")
        assert result.returncode == 2 and "cannot be written" in result.stderr
        assert "%" not in result.stderr
    finally:
        parent.chmod(0o755)


# --- reproduce: its work in DIR.partial/, resumed ---------------------------------------------

SETTINGS = {"seeds": [3], "smoke": True, "overrides": {}}


def _partial(tmp_path: Path, settings: dict = SETTINGS) -> Path:
    """An unfinished reproduction's work directory, with one finished run."""
    from experiments.reproduce import open_work

    work, resuming = open_work(tmp_path / "repro", settings)
    assert work == tmp_path / "repro.partial" and not resuming
    (work / "runs").mkdir()
    _output(work / "runs" / "calibration_pid", {"run.json": '{"config": {}}', "log.csv": "t\n"})
    return work


def test_the_work_directory_is_visible_and_resumed_with_the_same_settings(tmp_path):
    from experiments.reproduce import open_work

    work = _partial(tmp_path)
    assert work.stat().st_mode & 0o777 == 0o777 & ~_umask()  # not mkdtemp's private 0700
    (work / "report.md").write_text("cut short")  # what a kill in the last step leaves
    (work / "runs" / ".t1_straight_1500_1.abc123.tmp").mkdir()  # an atomic write cut short
    run = _tree(work / "runs" / "calibration_pid")
    assert open_work(tmp_path / "repro", SETTINGS) == (work, True)
    assert sorted(p.name for p in work.iterdir()) == ["runs", "settings.json"]
    assert sorted(p.name for p in (work / "runs").iterdir()) == ["calibration_pid"]
    assert _tree(work / "runs" / "calibration_pid") == run


def test_other_settings_are_refused_until_force_discards_the_work(tmp_path):
    from experiments.reproduce import open_work

    work = _partial(tmp_path)
    other = {**SETTINGS, "overrides": {"bekker_n": 1.0}}
    with pytest.raises(ValueError, match=r"other settings \(--seed 3 --smoke\)"):
        open_work(tmp_path / "repro", other)
    assert (work / "runs" / "calibration_pid" / "log.csv").is_file()
    assert open_work(tmp_path / "repro", other, force=True) == (work, False)
    assert sorted(p.name for p in work.iterdir()) == ["settings.json"]


@pytest.mark.parametrize("where", ["my_notes.md", "runs/calibration_pid/my_notes.md",
                                   "runs/my_notes.md", "seed_4/my_notes.md"])
def test_a_users_file_in_the_work_directory_is_never_touched(tmp_path, where):
    from experiments.reproduce import open_work

    work = _partial(tmp_path)
    (work / where).parent.mkdir(parents=True, exist_ok=True)
    (work / where).write_text("mine")
    before = _tree(work)
    for force in (False, True):
        for settings in (SETTINGS, {**SETTINGS, "seeds": [1]}):
            with pytest.raises(ValueError, match="my_notes.md"):
                open_work(tmp_path / "repro", settings, force=force)
    assert _tree(work) == before


def test_a_directory_in_the_way_of_the_work_is_refused(tmp_path):
    from experiments.reproduce import open_work

    (tmp_path / "repro.partial").mkdir()
    (tmp_path / "repro.partial" / "thesis.tex").write_text("mine")
    with pytest.raises(ValueError, match=r"not an unfinished reproduction \(no settings.json\)"):
        open_work(tmp_path / "repro", SETTINGS, force=True)
    assert (tmp_path / "repro.partial" / "thesis.tex").read_text() == "mine"
    # one that has a settings.json, but no reproduction's: said so, not "no settings.json"
    for text, why in (("[]", "its settings.json is not a reproduction's"),
                      ('{"command": "sweep"}', "its settings.json is not a reproduction's"),
                      ("{cut", "its settings.json is unreadable")):
        (tmp_path / "repro.partial" / "settings.json").write_text(text)
        with pytest.raises(ValueError) as error:
            open_work(tmp_path / "repro", SETTINGS, force=True)
        assert error.value.describe("--out x", "--force") == (
            f"--out x: {tmp_path / 'repro.partial'} exists and is not an unfinished reproduction "
            f"({why}); move it away")
        assert (tmp_path / "repro.partial" / "settings.json").read_text() == text


def test_reproduce_force_keeps_a_reproduction_that_holds_notes(tmp_path):
    out = _output(tmp_path / "repro_copy", {"results.json": "{}", "report.md": "# old"})
    (out / "my_notes.md").write_text("mine")
    before = _tree(out)
    result = rover_sim("reproduce", "--smoke", "--out", out, "--force")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "my_notes.md" in result.stderr and "runs" not in result.stderr
    assert _tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["repro_copy"]


def test_a_failed_final_rename_keeps_the_finished_reproduction(tmp_path, monkeypatch):
    from cli.reproduce import finish

    work = _partial(tmp_path)
    (work / "results.json").write_text("{}")
    before = _tree(work)

    def busy(src, dst):
        raise OSError(errno.EBUSY, os.strerror(errno.EBUSY), str(src))

    monkeypatch.setattr(atomic.os, "rename", busy)
    with pytest.raises(ValueError, match=r"busy\); the finished reproduction stays in"):
        finish(work, tmp_path / "repro")
    assert {k: v for k, v in _tree(work).items() if k != MANIFEST} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["repro.partial"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _stamps(runs: Path) -> dict[str, tuple[int, int]]:
    return {p.relative_to(runs).as_posix(): (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in runs.rglob("*") if p.is_file()}


def _wait_for_group_to_end(pgid: int, deadline: float) -> None:
    while True:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return
        assert time.monotonic() < deadline, "worker processes outlived the killed reproduce"
        time.sleep(0.1)


def _comparable(out: Path) -> tuple[dict, dict]:
    """results.json without the timings, and every run's files (run.json without its timing)."""
    data = json.loads((out / "results.json").read_text())
    for key in ("wall_time_s", "jobs", "resumed_runs"):
        data.pop(key)
    data["claims"] = [c for c in data["claims"] if c["id"] != 6]  # the cost claim: timed
    files = _tree(out / "runs")
    for name in [k for k in files if k.endswith("run.json") or k.endswith(MANIFEST)]:
        info = json.loads(files.pop(name))
        if name.endswith("run.json"):
            files[name] = {k: v for k, v in info.items() if not k.endswith("wall_time_s")}
    return data, files


def test_a_killed_reproduction_resumes_with_identical_results(tmp_path, smoke_reproduction):
    """kill -9 after a few runs: nothing hidden is left, only DIR.partial/; the same command
    reuses the finished runs (not rewritten) and gives what an uninterrupted reproduction gives."""
    out, log = tmp_path / "work" / "repro", tmp_path / "stderr.txt"
    command = [sys.executable, "-m", "cli", "reproduce", "--smoke", "--seed", "3", "--out",
               str(out)]
    with open(log, "w") as stderr:
        proc = subprocess.Popen([*command, "--jobs", "1"], stderr=stderr, cwd=ROOT,
                                start_new_session=True)
    runs = tmp_path / "work" / "repro.partial" / "runs"
    deadline = time.monotonic() + 600
    while len(list(runs.glob("[!.]*"))) < 2:  # kill it once two runs are finished
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    _wait_for_group_to_end(proc.pid, deadline)
    assert "Traceback" not in log.read_text() and "leaked" not in log.read_text()
    assert sorted(p.name for p in (tmp_path / "work").iterdir()) == ["repro.partial"]
    finished = sorted(p.name for p in runs.glob("[!.]*"))
    before = _stamps(runs)

    second = rover_sim(*command[3:], "--jobs", "2")
    assert second.returncode == 0, second.stderr
    assert f"resuming: {len(finished)} of 8 runs already done" in second.stderr
    assert not any(f"runs/{name} " in second.stderr for name in finished)  # not rerun
    assert sorted(p.name for p in (tmp_path / "work").iterdir()) == ["repro"]
    after = _stamps(out / "runs")
    assert {k: after[k] for k in before if not k.startswith(".")} == {
        k: v for k, v in before.items() if not k.startswith(".")}
    assert json.loads((out / "results.json").read_text())["resumed_runs"] == len(finished)

    fresh, _ = smoke_reproduction  # the same command, uninterrupted (tests/conftest.py)
    (resumed, resumed_files), (uninterrupted, files) = (_comparable(out), _comparable(fresh))
    assert sorted(resumed_files) == sorted(files)
    assert [k for k in files if resumed_files[k] != files[k]] == []
    assert resumed == uninterrupted


def test_the_cost_claim_never_holds_on_a_resumed_reproduction():
    """Reused runs were not timed: the wall time of a resumed reproduction proves nothing."""
    from experiments.claims import claim_cost

    timed = {"wall_time_s": 30.0, "jobs": 2, "smoke": False}
    assert claim_cost({**timed, "resumed_runs": 0})["holds"]
    resumed = claim_cost({**timed, "resumed_runs": 12})
    assert not resumed["holds"] and "resumed: 12 runs reused" in resumed["detail"]


# --- --force replaces only a regular file (issue 18 item 9) ------------------------------------


def _special(tmp_path: Path, kind: str) -> Path:
    """A FIFO, a Unix socket or a symbolic link in ``tmp_path``, as a user's path may be."""
    import socket

    path = tmp_path / f"{kind}.csv"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "socket":
        server = socket.socket(socket.AF_UNIX)
        server.bind(str(path))
        server.close()  # the socket's node stays
    else:
        (tmp_path / "target.csv").write_text("mine")
        path.symlink_to(tmp_path / "target.csv")
    return path


@pytest.mark.parametrize("kind", ["fifo", "socket", "link"])
def test_atomic_file_never_replaces_what_is_not_a_regular_file(tmp_path, kind):
    """The last guard, just before the rename: whatever the caller checked, a FIFO, a socket or
    a link stays what it was, and no temporary is left beside it."""
    path = _special(tmp_path, kind)
    before = os.lstat(path)
    with pytest.raises(OutputNotOursError, match="not replaced, even with force=True") as caught:
        with atomic.atomic_file(path) as tmp:
            tmp.write_text("t,x,y,theta\n")
    assert caught.value.path == path
    after = os.lstat(path)
    assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        {path.name, *(["target.csv"] if kind == "link" else [])})


def test_a_device_is_refused_before_any_work_even_with_force():
    """/dev/null is checked, never touched: the check raises before any temporary exists."""
    for force in (False, True):
        with pytest.raises(OutputNotOursError, match="/dev/null is a character device"):
            atomic.check_file_replaceable("/dev/null", force=force)
    assert Path("/dev/null").is_char_device()
    with pytest.raises(OutputExistsError, match="exists; choose a new one, or force=True"):
        atomic.check_file_replaceable(__file__, force=False)
    atomic.check_file_replaceable(__file__, force=True)  # a regular file may be replaced


@pytest.mark.parametrize("kind", ["fifo", "socket"])
def test_odometry_force_never_replaces_a_fifo_or_a_socket(recorded, tmp_path, kind):
    path = _special(tmp_path, kind)
    result = rover_sim("odometry", recorded / "run" / "log.csv", "--rule", "er1",
                       "--metres-per-count", "7e-5", "--track-width", "0.4", "--trajectory",
                       path, "--force")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert f"--trajectory {path} is a" in result.stderr
    assert "not replaced, even with --force" in result.stderr
    assert not stat_is_regular(path)


def stat_is_regular(path: Path) -> bool:
    import stat

    return stat.S_ISREG(os.lstat(path).st_mode)


def test_a_fifo_as_recording_or_run_directory_is_refused_and_never_opened(tmp_path):
    """A FIFO named FILE.rrd is not opened to read its header (that would block)."""
    fifo = tmp_path / "pipe.rrd"
    os.mkfifo(fifo)
    with pytest.raises(OutputNotOursError, match="is a FIFO"):
        check_recording(fifo, force=True)
    assert not is_recording(fifo)
    monkey_dir = tmp_path / "fifo_out"
    os.mkfifo(monkey_dir)
    with pytest.raises(OutputNotOursError, match="is a FIFO"):
        check_out_dir(monkey_dir, force=True)


def test_a_name_too_long_is_one_line_in_the_command_s_words(tmp_path):
    """A 300-character --out: the file system's limit named, not a raw Errno 36."""
    long = tmp_path / ("a" * 300)
    with pytest.raises(OutputNotWritableError, match="has a name of 300 bytes") as caught:
        check_out_dir(long)
    assert caught.value.path == long
    result = _run("--out", long, "--quiet")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert f"--out {long} has a name of 300 bytes" in result.stderr
    assert "Errno" not in result.stderr and "%" not in result.stderr
    nested = tmp_path / ("b" * 300) / "run.rrd"  # a long name inside the path, not at its end
    with pytest.raises(OutputNotWritableError, match="has a name of 300 bytes"):
        check_recording(nested, force=False)


def test_the_library_s_output_errors_name_no_flag(tmp_path, monkeypatch):
    """A notebook's caller is told about force=True; the command about --force (cli.main)."""
    from cli.main import flag_words

    monkeypatch.chdir(tmp_path)
    run = _output(tmp_path / "run", {"run.json": "{}"})
    (run / "notes.md").write_text("mine")
    for force, kind in ((False, OutputExistsError), (True, OutputNotOursError)):
        with pytest.raises(kind) as caught:
            check_out_dir(run, force=force)
        assert "--" not in str(caught.value) and "force=True" in str(caught.value)
        assert caught.value.path == run
    args = type("Args", (), {"out": run, "force": True, "_parser": None})()
    assert flag_words(caught.value, args) == (f"{run} holds notes.md, which rover-sim did not "
                                             "write; not replaced")
