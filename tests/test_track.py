"""The sand track's heightfield (rover_sim.track): the fast smoothing and footprints are the
line-by-line and whole-grid computations they replace, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rover_sim.config import TrackConfig
from rover_sim.track import _gaussian_smooth, make_heightfield


def smooth_line_by_line(a: np.ndarray, sigma: float) -> np.ndarray:
    """The reference: each row, then each column, padded by reflection and convolved alone."""
    half = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    k /= k.sum()

    def smooth(line: np.ndarray) -> np.ndarray:
        return np.convolve(np.pad(line, half, "reflect"), k, "valid")

    return np.apply_along_axis(smooth, 0, np.apply_along_axis(smooth, 1, a))


def heights_whole_grid(config: TrackConfig, rng: np.random.Generator) -> np.ndarray:
    """The reference: every footprint computed over the whole grid, then the roughness."""
    length, width = config.length_m, config.width_m
    x = np.linspace(0.0, length, int(round(length / config.cell_m)) + 1) - config.start_margin_m
    y = np.linspace(-width / 2, width / 2, int(round(width / config.cell_m)) + 1)
    xx, yy = np.meshgrid(x, y)
    heights = np.zeros(xx.shape)
    n = rng.poisson(config.footprints_per_m2 * length * width)
    cx, cy = rng.uniform(x[0], x[-1], n), rng.uniform(y[0], y[-1], n)
    depth = config.footprint_depth_m * rng.uniform(0.5, 1.0, n)
    angle = rng.normal(0.0, 0.35, n)
    a, b = config.footprint_length_m / 2, config.footprint_width_m / 2
    for k in range(n):
        c, s = np.cos(angle[k]), np.sin(angle[k])
        dx, dy = xx - cx[k], yy - cy[k]
        r2 = ((c * dx + s * dy) / a) ** 2 + ((-s * dx + c * dy) / b) ** 2
        dent = np.where(r2 < 1.0, 0.5 * (1 + np.cos(np.pi * np.sqrt(r2))), 0.0)
        rim = np.where((r2 >= 1.0) & (r2 < 1.69), np.sin(np.pi * (np.sqrt(r2) - 1) / 0.3), 0)
        heights -= depth[k] * dent
        heights += 0.25 * depth[k] * np.clip(rim, 0, None)
    smooth = smooth_line_by_line(rng.standard_normal(xx.shape),
                                 max(config.roughness_length_m / config.cell_m, 0.5))
    smooth *= config.roughness_m / max(smooth.std(), 1e-12)
    return heights + smooth


@pytest.mark.parametrize("sigma", [0.5, 1.6, 2.4, 5.0, 10.0])
def test_smoothing_equals_line_by_line_bit_for_bit(sigma: float) -> None:
    for seed in range(10):
        a = np.random.default_rng(seed).standard_normal((41, 241))
        assert np.array_equal(_gaussian_smooth(a, sigma), smooth_line_by_line(a, sigma))


@pytest.mark.parametrize("changes", [{}, {"roughness_length_m": 0.3}, {"cell_m": 0.02},
                                     {"footprints_per_m2": 6.0}])
def test_heightfield_equals_the_whole_grid_computation_bit_for_bit(changes: dict) -> None:
    config = dataclasses.replace(TrackConfig(), **changes)
    for seed in range(20):
        field = make_heightfield(config, np.random.default_rng(seed))
        reference = heights_whole_grid(config, np.random.default_rng(seed))
        assert np.array_equal(field.heights, reference)


def test_smoothing_keeps_a_constant_field() -> None:
    """A normalised kernel with reflecting edges leaves a constant as it is (to rounding)."""
    assert np.allclose(_gaussian_smooth(np.full((20, 30), 2.5), 1.6), 2.5, rtol=0, atol=1e-15)
