"""rover_sim.paths.brent_root: scipy.optimize.brentq's root, bit for bit, without scipy.

The winding path's lobe height is solved with it; a different last bit would move every vertex
of the path and so every winding run. Held against scipy on the path's own equation and on
functions that take each branch (secant, inverse quadratic, bisection, a root at an end), and
the bracket check. A fresh interpreter builds the winding path without importing scipy.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

from rover_sim.paths import WINDING_MAX_ABS_Y_M, brent_root, winding_path

FUNCTIONS = {  # name: (f, a, b)
    "cubic": (lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0),
    "cos": (lambda x: math.cos(x) - x, 0.0, 1.0),
    "flat_then_steep": (lambda x: math.expm1(30.0 * (x - 0.9)) - 1e-3, 0.0, 1.0),
    "step_like": (lambda x: math.tanh(200.0 * (x - 0.123)), 0.0, 1.0),
    "root_at_a": (lambda x: x, 0.0, 1.0),
    "root_at_b": (lambda x: x - 1.0, 0.0, 1.0),
    "decreasing": (lambda x: 0.3 - x * x, 0.0, 2.0),
}


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
@pytest.mark.parametrize("xtol", [1e-12, 1e-6, 2e-3])
def test_root_is_scipys_bit_for_bit(name, xtol):
    f, a, b = FUNCTIONS[name]
    assert repr(brent_root(f, a, b, xtol=xtol)) == repr(brentq(f, a, b, xtol=xtol))


def test_winding_lobe_height_is_scipys():
    """The winding path's own equation: the same amplitude, so the same vertices."""
    x = np.linspace(0.0, 10.0, 20001)
    unit = np.sin(np.linspace(0.0, 7.0 * math.pi, x.size))

    def excess(amplitude: float) -> float:
        return float(np.sum(np.hypot(np.diff(x), amplitude * np.diff(unit)))) - 11.0

    got = brent_root(excess, 0.0, WINDING_MAX_ABS_Y_M, xtol=1e-12)
    assert got == brentq(excess, 0.0, WINDING_MAX_ABS_Y_M, xtol=1e-12)
    assert abs(excess(got)) < 1e-9


def test_same_signs_are_refused():
    with pytest.raises(ValueError, match="opposite signs"):
        brent_root(lambda x: x * x + 1.0, -1.0, 1.0, xtol=1e-9)


def test_winding_path_needs_no_scipy():
    code = ("import sys; from rover_sim.paths import winding_path; p = winding_path(); "
            "print(p.length_m, 'scipy.optimize' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[1] == "False"
    assert float(out[0]) == winding_path().length_m
