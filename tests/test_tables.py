"""The compiled CSV writer (``rover_sim.tables``) against Python's %-formatting, byte for byte, on
adversarial values; its read-back against numpy.loadtxt of the same text, bit for bit; a saved
run read back from its text against ``read_run`` of its files."""

from __future__ import annotations

import dataclasses
import decimal
import math

import numpy as np
import pytest

from conftest import assert_same_tables
from rover_sim import tables
from rover_sim.config import RunConfig
from rover_sim.run_files import read_run, read_saved, save_run, write_csv, write_run
from rover_sim.runner import simulate

FORMATS = ["%.9g", "%.17g", "%.4f", "%.9e", "%.0f", "%.0e", "%.0g", "%.1g", "%.2f", "%.20e",
           "%.25g", "%.12f"]


def python_rows(columns: list, formats: list[str]) -> str:
    """The rows as the Python writer formats them (one format string per row)."""
    row = ",".join(formats)
    return "".join(f"{row % cells}\n" for cells in zip(*[c.tolist() for c in columns],
                                                       strict=True))


def adversarial(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random bit patterns (every sign, NaN payloads, infinities), subnormals, exact decimal
    ties (odd multiples of powers of two), huge and tiny, zeros of both signs, round numbers,
    the edges of the double's range."""
    bits = rng.integers(0, 2**64, n, dtype=np.uint64, endpoint=False).view(np.float64)
    subnormal = (rng.integers(1, 2**52, n, dtype=np.uint64)
                 | (rng.integers(0, 2, n, dtype=np.uint64) << np.uint64(63))).view(np.float64)
    ties = np.ldexp(rng.integers(-2**20, 2**20, n) * 2 + 1.0, rng.integers(-60, 30, n))
    scaled = (rng.random(n) - 0.5) * 10.0 ** rng.integers(-30, 30, n)
    scale = 10.0 ** rng.integers(0, 9, n)
    rounded = np.round(scaled * scale) / scale  # short decimals, e.g. 0.05, 1.25
    edges = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 5e-324, -5e-324,
                      2.2250738585072014e-308, 1.7976931348623157e308, -1.7976931348623157e308,
                      0.5, 1.5, 2.5, -0.5, 0.125, 0.375, 1e16, 1e17, 9.5, 99.5, 0.05, 0.00005,
                      123456789.5, 1234567895.0, 2.98023223876953125e-08])
    return np.concatenate([bits, subnormal, ties, scaled, rounded, midpoints(rng, n), edges])


def midpoints(rng: np.random.Generator, n: int) -> np.ndarray:
    """The doubles nearest to decimal midpoints of 1 to 17 significant digits (d...d5 x 10^k)
    and their neighbours a few ulps away: where a rounding decided from a nearby decimal goes
    wrong, if it ever does."""
    digits = rng.integers(1, 18, n)
    mantissas = [int(rng.integers(10 ** (d - 1), 10**d)) for d in digits]
    near = np.array([float(f"{m}5e{k}") for m, k in zip(mantissas, rng.integers(-320, 300, n),
                                                          strict=True)])
    steps = rng.integers(-3, 4, n)
    return np.where(np.isfinite(near), near + steps * np.spacing(near), near)


def test_the_library_is_built_and_used():
    """A build without the library would fall back silently: the suite says it is there."""
    assert tables.library() is not None
    assert tables.format_rows([np.array([0.5])], ["%.9g"]) == ("0.5\n", None)


@pytest.mark.parametrize("fmt", FORMATS)
def test_float_cells_are_pythons_byte_for_byte(fmt):
    values = adversarial(np.random.default_rng(FORMATS.index(fmt)), 20000)
    text, parsed = tables.format_rows([values], [fmt], read_back=True)
    assert text == python_rows([values], [fmt])
    # read back bit for bit as numpy.loadtxt reads that text (NaN: loadtxt's one NaN)
    expected = np.loadtxt(text.splitlines(), ndmin=1)
    np.testing.assert_array_equal(parsed[0].view(np.uint64), expected.view(np.uint64))


def test_the_ties_are_really_ties():
    """The sample holds exact ties of the formats (a cell whose exact decimal ends in 5 just
    past its precision), so ties-to-even is tested, not assumed."""
    values = adversarial(np.random.default_rng(7), 2000)
    ties = 0
    for x in values[np.isfinite(values) & (values != 0)]:
        exact = decimal.Decimal(float(x))
        digits = exact.as_tuple().digits
        fixed_places = -exact.as_tuple().exponent
        if fixed_places == 5 or (len(digits) == 10 and digits[-1] == 5):  # %.4f, %.9g
            ties += digits[-1] == 5
    assert ties >= 10


def test_integer_cells_and_integers_in_float_formats():
    rng = np.random.default_rng(3)
    counts = np.concatenate([rng.integers(-2**63, 2**63 - 1, 5000, dtype=np.int64, endpoint=True),
                             np.array([0, -1, 2**63 - 1, -2**63, 2**53 + 1, -(2**53) - 1])])
    small = rng.integers(-1000, 1000, len(counts)).astype(np.int16)
    columns, formats = [counts, counts, counts, small, small], ["%d", "%.9g", "%.17g", "%d",
                                                                 "%.4f"]
    text, parsed = tables.format_rows(columns, formats, read_back=True)
    assert text == python_rows(columns, formats)
    data = np.loadtxt(text.splitlines(), delimiter=",")
    for j in range(len(columns)):
        np.testing.assert_array_equal(parsed[j].view(np.uint64), data[:, j].view(np.uint64))


def test_a_long_table_is_written_in_pieces_to_the_same_text(monkeypatch):
    values = adversarial(np.random.default_rng(5), 3000)
    columns, formats = [values, -values, values / 3], ["%.4f", "%.9g", "%.17g"]
    whole = tables.format_rows(columns, formats)[0]
    monkeypatch.setattr(tables, "CHUNK", 1)  # two rows' worth per call
    assert tables.format_rows(columns, formats)[0] == whole == python_rows(columns, formats)


@pytest.mark.parametrize("columns, formats", [
    ([np.array([1.5, 2.7])], ["%d"]),  # Python's %d truncates a float: not the library's
    ([np.array([1.5])], ["%s"]), ([np.array([1.5])], ["%5.2f"]), ([np.array([1.5])], ["%+.3g"]),
    ([np.array([1.5])], ["%.9g "]), ([np.array([1.5])], ["%.123f"]),
    ([np.array([True, False])], ["%d"]), ([np.array([2**64 - 1], dtype=np.uint64)], ["%d"]),
    ([np.array([[1.5]])], ["%.9g"]), ([[1.5]], ["%.9g"]),
    ([np.array([1.5]), np.array([1.5, 2.5])], ["%.9g", "%.9g"]), ([], []),
])
def test_what_the_library_does_not_take_is_left_to_python(columns, formats, tmp_path):
    assert tables.format_rows(columns, formats) is None
    if len(columns) == 1 and isinstance(columns[0], np.ndarray) and columns[0].ndim == 1:
        write_csv(tmp_path / "t.csv", {"a": columns[0]}, {"a": formats[0]})
        assert (tmp_path / "t.csv").read_text() == "a\n" + python_rows(columns, formats)


def test_without_the_library_write_csv_writes_the_same_bytes(monkeypatch, tmp_path):
    values = adversarial(np.random.default_rng(11), 2000)
    counts = np.arange(len(values), dtype=np.int64) - 1000
    columns = {"t": np.abs(values), "lf": counts, "gyro_z": values, "x": -values}
    formats = {"t": "%.4f", "lf": "%d", "gyro_z": "%.9e"}
    write_csv(tmp_path / "compiled.csv", columns, formats)
    monkeypatch.setattr(tables, "_library", None)
    write_csv(tmp_path / "python.csv", columns, formats)
    assert (tmp_path / "compiled.csv").read_bytes() == (tmp_path / "python.csv").read_bytes()


@pytest.fixture(scope="module")
def result():
    return simulate(RunConfig(path="straight", speed_mm_s=1500.0, seed=2))


@pytest.mark.parametrize("compiled", [True, False])
def test_a_saved_run_reads_back_as_read_run_reads_its_files(result, tmp_path, compiled,
                                                            monkeypatch):
    if not compiled:
        monkeypatch.setattr(tables, "_library", None)
    saved = read_saved(tmp_path / "saved", save_run(result, tmp_path / "saved"))
    write_run(result, tmp_path / "written")
    for name in ("log.csv", "truth.csv", "series.csv", "model.xml", "run.json",
                 "manifest.json"):
        assert (tmp_path / "saved" / name).read_bytes() == (tmp_path / "written" / name
                                                              ).read_bytes()
    read = read_run(tmp_path / "saved", series=False)
    assert list(saved) == list(read) == ["info", "log", "truth"]
    assert saved["info"] == read["info"]
    assert_same_tables(saved, read)


def test_a_saved_run_that_fails_the_log_contract_is_the_same_error(result, tmp_path):
    """What read_run refuses in a run's files, read_saved refuses in its text, in the same
    words (here a count that is no integer is out of reach, so a NaN time)."""
    log = {**result.log, "t": result.log["t"].copy()}
    log["t"][3] = math.nan
    broken = dataclasses.replace(result, log=log)
    written = save_run(broken, tmp_path / "saved")
    with pytest.raises(ValueError) as from_text:
        read_saved(tmp_path / "saved", written)
    with pytest.raises(ValueError) as from_files:
        read_run(tmp_path / "saved", series=False)
    assert str(from_text.value) == str(from_files.value)


def test_a_library_that_does_not_load_leaves_the_tables_to_python(monkeypatch, tmp_path):
    broken = tmp_path / "librover_tables.so"
    broken.write_bytes(b"not a shared library")
    monkeypatch.setattr(tables, "LIBRARY", broken)
    monkeypatch.setattr(tables, "_library", False)
    assert tables.library() is None and tables.format_rows([np.array([0.5])], ["%.9g"]) is None
    write_csv(tmp_path / "t.csv", {"a": np.array([0.5, -0.0])}, {})
    assert (tmp_path / "t.csv").read_text() == "a\n0.5\n-0\n"
