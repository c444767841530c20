"""rover-sim plot: one run as a PNG, written without touching anything else."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import rover_sim

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("plot") / "run"
    done = rover_sim("run", "--path", "winding", "--speed", "600", "--seed", "3", "--out",
                     str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    return out


def test_plot_writes_a_png_into_the_run_and_its_manifest(run_dir):
    out = rover_sim("plot", str(run_dir))
    assert out.returncode == 0, out.stderr
    png = run_dir / "plot.png"
    assert out.stdout.strip() == str(png) and png.read_bytes()[:8] == PNG
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["files"]["plot.png"]["bytes"] == png.stat().st_size
    # the run is still rover-sim's alone: --force may replace it
    again = rover_sim("run", "--path", "winding", "--speed", "600", "--seed", "3", "--out",
                      str(run_dir), "--force", "--quiet")
    assert again.returncode == 0, again.stderr


def test_plot_refuses_to_replace_what_it_should_not(run_dir, tmp_path):
    notes = tmp_path / "notes.png"
    notes.write_text("my notes, not a picture")
    for args, needle in ((["--out", str(notes)], "exists"),
                         (["--out", str(notes), "--force"], "is not a PNG"),
                         (["--out", str(tmp_path / "x.jpg")], "FILE.png")):
        out = rover_sim("plot", str(run_dir), *args)
        assert out.returncode == 2 and needle in out.stderr and out.stderr.count("\n") == 1
    assert notes.read_text() == "my notes, not a picture"
    missing = rover_sim("plot", str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "not a run directory" in missing.stderr


def test_the_recording_view_keeps_is_in_the_runs_manifest(run_dir):
    out = rover_sim("view", str(run_dir), "--rrd-only")
    assert out.returncode == 0, out.stderr
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert "recording.rrd" in manifest["files"]
    again = rover_sim("run", "--path", "winding", "--speed", "600", "--seed", "3", "--out",
                      str(run_dir), "--force", "--quiet")
    assert again.returncode == 0, again.stderr


def _damaged(run_dir, tmp_path, name, damage):
    """A copy of the run (without its manifest) with one file damaged by ``damage(path)``."""
    import shutil

    copy = tmp_path / name
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("manifest.json", "*.png",
                                                                   "*.rrd"))
    damage(copy)
    return copy


def _replace_cell(path, row, column, value):
    lines = path.read_text().split("\n")
    j = lines[0].split(",").index(column)
    cells = lines[row].split(",")
    cells[j] = value
    lines[row] = ",".join(cells)
    path.write_text("\n".join(lines))


def _cut(path, keep, line_end):
    """Cut the file inside a row (just after a comma, half-way), with or without a line end."""
    text = path.read_text()
    at = text.index(",", int(len(text) * keep)) + 1
    path.write_text(text[:at] + ("\n" if line_end else ""))


DAMAGE = {
    "run.json {}": (lambda d: (d / "run.json").write_text("{}\n"),
                    "run.json has no 'metres_per_count': not a run's record"),
    "run.json negative": (lambda d: (d / "run.json").write_text(json.dumps(
        {**json.loads((d / "run.json").read_text()), "track_width_m": -1})),
        "run.json: 'track_width_m' is -1, not a positive number"),
    "nan count": (lambda d: _replace_cell(d / "log.csv", 5, "lb", "nan"),
                  "log.csv: row 5 (line 6), column 'lb': nan is not an integer count"),
    "wrapped count": (lambda d: _replace_cell(d / "log.csv", 9, "rf", "-65000"),
                      "log.csv: row 9 (line 10), column 'rf': "),
    "truth cut in a row": (lambda d: _cut(d / "truth.csv", 0.5, False),
                           "truth.csv is cut short: its last line has no line end"),
    "truth cut at a row's end": (lambda d: _cut(d / "truth.csv", 0.5, True),
                                 ": the file is cut short or damaged"),
    "no log.csv": (lambda d: (d / "log.csv").unlink(), "no log.csv"),
    # plot's KeyError 'lf' traceback: a truth.csv of the pose alone, no wheel's angle or slip
    "truth without wheels": (lambda d: _keep_columns(d / "truth.csv", 4),
                             "truth.csv has no column 'angle_lf'"),
    # view wrote a recording with its plots cut, RerunWarnings on stderr, exit 0
    "series short": (lambda d: _keep_rows(d / "series.csv", 100),
                     "series.csv has 99 rows, log.csv"),
}


def _keep_rows(path, n):
    path.write_text("".join(path.read_text().splitlines(keepends=True)[:n]))


def _keep_columns(path, n):
    path.write_text("".join(",".join(line.split(",")[:n]).rstrip("\n") + "\n"
                            for line in path.read_text().splitlines()))


@pytest.mark.parametrize("case", list(DAMAGE))
def test_the_run_reader_refuses_a_damaged_run_in_one_line(run_dir, tmp_path, case):
    """Issue 18 item 9: KeyError 'track_width_m', an IndexError in the log check, numpy's
    `usecols` hint and a raw Errno were what these gave; plot and view read through here."""
    from rover_sim.run_files import read_run

    damage, message = DAMAGE[case]
    damaged = _damaged(run_dir, tmp_path, "damaged", damage)
    with pytest.raises(ValueError) as err:
        read_run(damaged)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("case", ["run.json {}", "nan count", "truth without wheels",
                                  "series short"])
def test_plot_and_view_refuse_a_damaged_run_in_one_line(run_dir, tmp_path, case):
    damage, message = DAMAGE[case]
    damaged = _damaged(run_dir, tmp_path, "damaged", damage)
    before = sorted(p.name for p in damaged.iterdir())
    for args in (["plot", damaged, "--out", tmp_path / "p.png"],
                 ["view", damaged, "--save", tmp_path / "v.rrd"]):
        out = rover_sim(*args)
        assert out.returncode == 2 and out.stdout == "", (args, out.stderr)
        assert out.stderr.count("\n") == 1 and message in out.stderr, out.stderr
    assert sorted(p.name for p in damaged.iterdir()) == before
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "v.rrd").exists()


def test_series_wheel_rates_are_read_as_rates_not_counts(run_dir):
    """series.csv's rate_lf starts with 'r' like an encoder: it was truncated to int64."""
    from rover_sim.run_files import read_run

    files = read_run(run_dir)
    rate = files["series"]["rate_lf"]
    assert rate.dtype == np.float64 and np.any(rate != np.round(rate))
    assert files["log"]["lf"].dtype == np.int64


def test_a_recording_rrd_that_is_no_recording_is_neither_opened_nor_replaced(run_dir, tmp_path):
    """view returned DIR/recording.rrd whatever it held (the viewer then opened a text file)."""
    damaged = _damaged(run_dir, tmp_path, "damaged", lambda d: (d / "recording.rrd").write_text(
        "my notes"))
    out = rover_sim("view", damaged, "--rrd-only")
    assert out.returncode == 2, out.stderr
    assert out.stderr.splitlines() == [
        f"rover-sim view: error: {damaged / 'recording.rrd'} is not a Rerun recording; move it "
        "away, and a new one is built there"]
    assert (damaged / "recording.rrd").read_text() == "my notes"
