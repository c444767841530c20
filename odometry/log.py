"""The encoder/gyro log: reading, validating and differencing it.

Log contract (CSV with a header row):

- ``t``: time in s, strictly increasing.
- ``gyro_z``: mean yaw rate in rad/s (counter-clockwise positive) over the interval that *ends*
  at that row; the first row is the starting state and its ``gyro_z`` is unused.
- one column per wheel encoder, named ``l...`` (left side) or ``r...`` (right side), e.g.
  ``lf, lb, rf, rb`` (Pioneer) or ``lf, lm, lb, rf, rm, rb`` (six wheels). Values are cumulative
  integer counts; within a side the file's column order is kept (first = front, last = back).

No other column is allowed. Per-interval counts C (Eq. 2's C) are differences of consecutive rows
and the sampling period T (Eq. 3-4) is the difference of consecutive ``t``.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["EncoderLog", "LogError", "MAX_ABS_COUNT", "from_arrays", "read_log"]

# Cumulative counts are kept within +-2**53 so that they are exact in float64 and their
# differences cannot overflow int64.
MAX_ABS_COUNT = 2**53


class LogError(ValueError):
    """A log that breaks the contract; the message names the offending row or column."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _first_bad(mask: np.ndarray) -> int:
    """1-based data row of the first True in ``mask`` (shape (N,))."""
    return int(np.flatnonzero(mask)[0]) + 1


@dataclass(frozen=True)
class EncoderLog:
    """A validated log of N rows (N - 1 = M sampling intervals).

    Attributes:
        t: (N,) float64, s, strictly increasing.
        gyro_z: (N,) float64, rad/s; ``gyro_z[i]`` is the mean rate over interval (i-1, i].
        left, right: (N, k_L) and (N, k_R) int64 cumulative counts, k >= 1.
        left_names, right_names: column names, in file order.

    Rows are numbered from 1 (the starting state) in error messages.
    """

    t: np.ndarray
    gyro_z: np.ndarray
    left: np.ndarray
    right: np.ndarray
    left_names: tuple[str, ...]
    right_names: tuple[str, ...]

    def __post_init__(self) -> None:
        t, g = self.t, self.gyro_z
        if t.ndim != 1 or t.dtype != np.float64 or g.shape != t.shape or g.dtype != np.float64:
            raise LogError("t and gyro_z must be float64 arrays of the same shape (N,)")
        n = t.shape[0]
        if n == 0:
            raise LogError("log has no data rows")
        for side, counts, names in (
            ("left", self.left, self.left_names),
            ("right", self.right, self.right_names),
        ):
            if counts.ndim != 2 or counts.shape[1] == 0:
                prefix = side[0]
                raise LogError(f"no {side}-side encoder column (names starting with '{prefix}')")
            if counts.shape[0] != n or counts.dtype != np.int64:
                raise LogError(f"{side} counts must be an int64 array of shape (N={n}, k)")
            if len(names) != counts.shape[1]:
                raise LogError(f"{len(names)} {side} names for {counts.shape[1]} columns")
            big = np.abs(counts) > MAX_ABS_COUNT
            if big.any():
                row, col = np.argwhere(big)[0]
                raise LogError(f"row {row + 1}, column '{names[col]}': |count| exceeds 2**53")
        if not np.isfinite(t).all():
            raise LogError(f"row {_first_bad(~np.isfinite(t))}, column 't': not finite")
        if n > 1:
            step = np.diff(t) > 0
            if not step.all():
                row = int(np.flatnonzero(~step)[0]) + 2
                raise LogError(f"row {row}, column 't': t is not strictly increasing")
            bad = ~np.isfinite(g[1:])
            if bad.any():
                raise LogError(f"row {_first_bad(bad) + 1}, column 'gyro_z': not finite")
        for field in ("t", "gyro_z", "left", "right"):
            object.__setattr__(self, field, _readonly(np.array(getattr(self, field))))

    @property
    def n_intervals(self) -> int:
        """M, the number of sampling intervals (rows - 1)."""
        return self.t.shape[0] - 1

    def period(self) -> np.ndarray:
        """Sampling periods T_i in s, shape (M,)."""
        return np.diff(self.t)

    def rate(self) -> np.ndarray:
        """Gyro yaw rate omega_z per interval in rad/s, shape (M,) (a view)."""
        return self.gyro_z[1:]

    def interval_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-interval counts C (Eq. 2), left (M, k_L) and right (M, k_R), int64."""
        return np.diff(self.left, axis=0), np.diff(self.right, axis=0)


def _as_counts(a: object, names: Sequence[str], side: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise LogError(f"{side} counts must have shape (N, k), got {arr.shape}")
    if arr.dtype == np.int64:
        return np.array(arr)
    if arr.dtype.kind in "iub":
        out = arr.astype(np.int64)
        if arr.dtype.kind == "u" and (arr > MAX_ABS_COUNT).any():
            raise LogError(f"{side} counts exceed 2**53")
        return out
    if arr.dtype.kind != "f":
        raise LogError(f"{side} counts must be integers, got dtype {arr.dtype}")
    finite = np.isfinite(arr)
    integral = finite & (np.abs(arr) <= MAX_ABS_COUNT)
    integral[integral] = arr[integral] == np.floor(arr[integral])
    if not integral.all():
        row, col = np.argwhere(~integral)[0]
        value = float(arr[row, col])
        raise LogError(f"row {row + 1}, column '{names[col]}': count {value!r} is not an integer")
    return arr.astype(np.int64)


def from_arrays(
    t: object,
    gyro_z: object,
    left: object,
    right: object,
    *,
    left_names: Sequence[str] | None = None,
    right_names: Sequence[str] | None = None,
) -> EncoderLog:
    """Build a validated log from arrays (copied).

    Args:
        t: (N,) s. gyro_z: (N,) rad/s (row 0 unused).
        left, right: (N, k) or (N,) cumulative counts; integer dtype or integral floats.
        left_names, right_names: default ``l0, l1, ...`` / ``r0, r1, ...``.
    """
    t_arr = np.array(t, dtype=np.float64)
    g_arr = np.array(gyro_z, dtype=np.float64)
    k_l = np.asarray(left).shape[1:] or (1,)
    k_r = np.asarray(right).shape[1:] or (1,)
    ln = tuple(left_names) if left_names is not None else tuple(f"l{i}" for i in range(k_l[0]))
    rn = tuple(right_names) if right_names is not None else tuple(f"r{i}" for i in range(k_r[0]))
    return EncoderLog(
        t=t_arr,
        gyro_z=g_arr,
        left=_as_counts(left, ln, "left"),
        right=_as_counts(right, rn, "right"),
        left_names=ln,
        right_names=rn,
    )


def _split_header(header: list[str]) -> tuple[int, int, list[int], list[int]]:
    """Column indices of t, gyro_z, left and right encoders; refuses anything else."""
    seen: set[str] = set()
    left: list[int] = []
    right: list[int] = []
    t_col = g_col = -1
    for j, raw in enumerate(header):
        name = raw.strip()
        if not name:
            raise LogError(f"column {j + 1} has an empty name")
        if name in seen:
            raise LogError(f"column '{name}' appears twice")
        seen.add(name)
        if name == "t":
            t_col = j
        elif name == "gyro_z":
            g_col = j
        elif name.startswith("l"):
            left.append(j)
        elif name.startswith("r"):
            right.append(j)
        else:
            raise LogError(
                f"unknown column '{name}' (allowed: t, gyro_z, and encoders named l... or r...)"
            )
    if t_col < 0:
        raise LogError("missing column 't'")
    if g_col < 0:
        raise LogError("missing column 'gyro_z'")
    if not left:
        raise LogError("no left-side encoder column (names starting with 'l')")
    if not right:
        raise LogError("no right-side encoder column (names starting with 'r')")
    return t_col, g_col, left, right


def _parse_column(cells: list[str], lines: list[int], name: str, *, integer: bool) -> np.ndarray:
    """Vectorised parse of one column; on failure, parse cell by cell to name the bad row."""
    try:
        return np.array(cells, dtype=str).astype(np.int64 if integer else np.float64)
    except (ValueError, OverflowError):
        pass
    values: list[int | float] = []
    for i, cell in enumerate(cells):
        try:
            value = int(cell) if integer else float(cell)
            if integer and abs(value) > MAX_ABS_COUNT:
                raise OverflowError
        except (ValueError, OverflowError):
            what = "an integer count within +-2**53" if integer else "a number"
            raise LogError(
                f"row {i + 1} (line {lines[i]}), column '{name}': {cell!r} is not {what}"
            ) from None
        values.append(value)
    return np.array(values, dtype=np.int64 if integer else np.float64)


def read_log(path: str | os.PathLike[str]) -> EncoderLog:
    """Read and validate a CSV log (see the module docstring for the contract).

    Raises LogError naming the row (1 = first data row; the file line is given too) or column.
    Blank lines are skipped.
    """
    # utf-8-sig: a byte-order mark (spreadsheet exports) is not part of the first column name.
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            text = f.read()
    except UnicodeDecodeError:
        raise LogError(f"{os.fspath(path)}: not a UTF-8 text CSV file") from None
    if "\x00" in text:  # numpy's string parse would drop it silently
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise LogError(f"{os.fspath(path)}: line {line} holds a NUL byte (not a text CSV)")
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader)
    except StopIteration:
        raise LogError(f"{os.fspath(path)}: empty file (no header row)") from None
    except csv.Error as exc:
        raise LogError(f"{os.fspath(path)}: line 1: {exc}") from None
    try:
        t_col, g_col, left, right = _split_header(header)
    except LogError as exc:
        raise LogError(f"{os.fspath(path)}: {exc}") from None
    ncol = len(header)
    rows: list[list[str]] = []
    lines: list[int] = []
    try:
        for row in reader:
            if not row or (len(row) == 1 and not row[0].strip()):
                continue
            if len(row) != ncol:
                raise LogError(
                    f"{os.fspath(path)}: row {len(rows) + 1} (line {reader.line_num}) has "
                    f"{len(row)} fields, the header has {ncol}"
                )
            rows.append(row)
            lines.append(reader.line_num)
    except csv.Error as exc:
        raise LogError(f"{os.fspath(path)}: line {reader.line_num}: {exc}") from None
    if not rows:
        raise LogError(f"{os.fspath(path)}: no data rows after the header")
    columns = list(zip(*rows, strict=True))
    names = [h.strip() for h in header]

    def parse(j: int, integer: bool) -> np.ndarray:
        cells = [c.strip() for c in columns[j]]
        return _parse_column(cells, lines, names[j], integer=integer)

    try:
        return from_arrays(
            parse(t_col, False),
            parse(g_col, False),
            np.stack([parse(j, True) for j in left], axis=1),
            np.stack([parse(j, True) for j in right], axis=1),
            left_names=[names[j] for j in left],
            right_names=[names[j] for j in right],
        )
    except LogError as exc:
        raise LogError(f"{os.fspath(path)}: {exc}") from None
