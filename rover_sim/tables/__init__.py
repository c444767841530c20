"""A CSV table's rows as text, compiled: the cells of ``rover_sim.run_files.write_csv``.

``rows.cc`` formats each cell as Python's ``"%.9g" % value`` (``%.<p>g``, ``%.<p>e``,
``%.<p>f``, ``%d``) gives it, byte for byte (its header says why that holds), about three times
faster; built by ``pip install`` into ``librover_tables.so`` beside this file (a plain shared
library, as the plugins are, but linked to nothing of MuJoCo's) and called through ctypes.

:func:`format_rows` answers None for what it does not take: another format, a column that is
no 1-D numeric array, columns of unequal length, or no library (a build without a C++17
compiler: the extension is optional; or one that does not load). The caller then formats the
rows in Python, to the same text; tests/test_tables.py holds the two equal on adversarial
values and the library built.
"""

from __future__ import annotations

import ctypes
import re
from pathlib import Path

import numpy as np

LIBRARY = Path(__file__).resolve().parent / "librover_tables.so"
#: The formats the library writes: "%.<precision>{g,e,f}" (a float cell) and "%d" (an integer).
FORMAT = re.compile(r"%(?:\.(\d{1,2})([gef])|(d))")
#: The most bytes of a cell: %d of an int64; %.<p>e: sign, digit, point, p digits, e-308;
#: %.<p>g: at most as long as %.<p>e or "0.000" and p digits; %.<p>f: 309 digits before the point.
INT_CELL, E_CELL, G_CELL, F_CELL = 20, 9, 10, 312
#: Bytes of text formatted per call (a table of any length is written in pieces of this size).
CHUNK = 1 << 20
_FLOAT, _INT = 0, 1
_library: ctypes.CDLL | None | bool = False  # False: not looked for yet; None: not built


def library() -> ctypes.CDLL | None:
    """The compiled formatter (loaded once), or None if it is not built or does not load here
    (another machine's build: the Python formatter writes the same text)."""
    global _library
    if _library is False:
        _library = None
        try:
            lib = ctypes.CDLL(str(LIBRARY)) if LIBRARY.is_file() else None
        except OSError:
            lib = None
        if lib is not None:
            fn = lib.rover_tables_format
            fn.restype = ctypes.c_long
            fn.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_char_p,
                           ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_void_p,
                           ctypes.c_long, ctypes.c_long, ctypes.POINTER(ctypes.c_long),
                           ctypes.c_void_p]
            _library = lib
    return _library


def _column(values, fmt: str) -> tuple[np.ndarray, int, str, int, int] | None:
    """(the column as the library reads it, its kind, conversion, precision, cell bound), or
    None if the library does not write it as Python would."""
    match = FORMAT.fullmatch(fmt)
    if match is None or not isinstance(values, np.ndarray) or values.ndim != 1:
        return None
    kind = values.dtype.kind
    if kind == "u" and values.dtype.itemsize < 8:
        kind = "i"  # widened to int64 exactly
    if match[3]:  # "%d": Python's int(value) of a float is not the library's
        return (values.astype(np.int64), _INT, "d", 0, INT_CELL) if kind == "i" else None
    if kind not in "if":  # bool, uint64, complex, object, ...
        return None
    precision, conversion = int(match[1]), match[2]
    bound = {"e": E_CELL, "g": G_CELL, "f": F_CELL}[conversion] + precision
    # ints as Python's float(int) takes them: both round to the nearest double, ties to even
    column = np.ascontiguousarray(values, dtype=np.float64)
    return column, _FLOAT, conversion, precision, bound


def format_rows(columns: list, formats: list[str], *, read_back: bool = False
                ) -> tuple[str, list[np.ndarray] | None] | None:
    """(The rows' text, "cell,cell,...\\n" a row, each cell ``formats[c] % value``; with
    ``read_back`` each column as a reader parses that text back, float64), or None if the
    library cannot write them (module doc)."""
    lib = library()
    if lib is None or not columns or len(columns) != len(formats):
        return None
    cols = [_column(values, fmt) for values, fmt in zip(columns, formats, strict=True)]
    if any(c is None for c in cols) or len({len(c[0]) for c in cols}) != 1:
        return None
    n, k = len(cols[0][0]), len(cols)
    arrays = [c[0] for c in cols]  # kept alive while the library reads them
    pointers = (ctypes.c_void_p * k)(*[a.ctypes.data for a in arrays])
    kinds = (ctypes.c_int * k)(*[c[1] for c in cols])
    precisions = (ctypes.c_int * k)(*[c[3] for c in cols])
    conversions = "".join(c[2] for c in cols).encode()
    row_bound = sum(c[4] for c in cols) + k  # the commas and the line end
    parsed = [np.empty(n) for _ in cols] if read_back else []
    parsed_pointers = (ctypes.c_void_p * k)(*[a.ctypes.data for a in parsed]) if parsed else None
    buffer = np.empty(max(CHUNK, 2 * row_bound), dtype=np.uint8)
    parts, row, next_row = [], 0, ctypes.c_long(0)
    while row < n:
        written = lib.rover_tables_format(k, pointers, kinds, conversions, precisions, row, n,
                                          buffer.ctypes.data, len(buffer), row_bound,
                                          ctypes.byref(next_row), parsed_pointers)
        if written < 0:
            return None
        parts.append(buffer[:written].tobytes())
        row = next_row.value
    return b"".join(parts).decode("ascii"), (parsed if read_back else None)
