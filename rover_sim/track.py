"""The sand track: a seeded heightfield with footstep-like depressions (paper, Section 3).

"The track was 12 meters long, 2 meters wide, and about 3 centimeters thick ... generally
horizontal but there were small local irregularities caused by footsteps and prior traverses"
(Ojeda & Borenstein, Figure 5). The surface is the nominal level z = 0, minus footprint
depressions (smooth elliptical dents of a few cm), plus a smooth random roughness of a few mm.

Pure numpy: the MuJoCo side (writing the data into an ``MjSpec``) is in ``simulation.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rover_sim.config import TrackConfig


@dataclass(frozen=True)
class Heightfield:
    """A heightfield ready for MuJoCo.

    Attributes:
      heights: (nrow, ncol) surface height in metres; rows run along y from -size_y, columns
        along x from -size_x (MuJoCo's layout).
      centre: (x, y) of the field's centre in the world frame, metres.
      size_xy: (size_x, size_y) half-extents, metres.
    """

    heights: np.ndarray
    centre: tuple[float, float]
    size_xy: tuple[float, float]

    @property
    def z_min(self) -> float:
        return float(self.heights.min())

    @property
    def elevation(self) -> float:
        """MuJoCo's elevation size: the span of the data, metres (never zero)."""
        return max(float(self.heights.max() - self.heights.min()), 1e-4)

    def normalised(self) -> np.ndarray:
        """Data in [0, 1] spanning exactly 0 to 1 (MuJoCo requires it to save the model)."""
        span = self.heights.max() - self.heights.min()
        if span <= 0:
            data = np.zeros_like(self.heights)
            data[0, 0] = 1.0  # a 0.1 mm pin in a corner keeps the span exact; off the track
            return data
        return (self.heights - self.heights.min()) / span

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear surface height (m) at world points; for tests and visualisation."""
        nrow, ncol = self.heights.shape
        sx, sy = self.size_xy
        u = (np.asarray(x) - self.centre[0] + sx) / (2 * sx) * (ncol - 1)
        v = (np.asarray(y) - self.centre[1] + sy) / (2 * sy) * (nrow - 1)
        u = np.clip(u, 0, ncol - 1.000001)
        v = np.clip(v, 0, nrow - 1.000001)
        i, j = v.astype(int), u.astype(int)
        fv, fu = v - i, u - j
        h = self.heights
        return (
            h[i, j] * (1 - fu) * (1 - fv)
            + h[i, j + 1] * fu * (1 - fv)
            + h[i + 1, j] * (1 - fu) * fv
            + h[i + 1, j + 1] * fu * fv
        )


def make_heightfield(config: TrackConfig, rng: np.random.Generator) -> Heightfield:
    """Generate the track surface from its config and a seeded generator."""
    length, width = config.length_m, config.width_m
    ncol = int(round(length / config.cell_m)) + 1
    nrow = int(round(width / config.cell_m)) + 1
    x = np.linspace(0.0, length, ncol) - config.start_margin_m
    y = np.linspace(-width / 2, width / 2, nrow)
    xx, yy = np.meshgrid(x, y)  # (nrow, ncol)
    heights = np.zeros((nrow, ncol))

    # Footprints: elliptical dents, long axis roughly along the track (people walk along it).
    n_prints = rng.poisson(config.footprints_per_m2 * length * width)
    if n_prints and config.footprint_depth_m > 0:
        cx = rng.uniform(x[0], x[-1], n_prints)
        cy = rng.uniform(y[0], y[-1], n_prints)
        depth = config.footprint_depth_m * rng.uniform(0.5, 1.0, n_prints)
        angle = rng.normal(0.0, 0.35, n_prints)
        a, b = config.footprint_length_m / 2, config.footprint_width_m / 2
        # each dent and its rim lie within 1.3 of the long semi-axis of its centre; outside,
        # they add exactly nothing, so only the cells of that square are computed
        reach = 1.3 * max(a, b) + config.cell_m
        for k in range(n_prints):
            rows = slice(np.searchsorted(y, cy[k] - reach), np.searchsorted(y, cy[k] + reach))
            cols = slice(np.searchsorted(x, cx[k] - reach), np.searchsorted(x, cx[k] + reach))
            c, s = np.cos(angle[k]), np.sin(angle[k])
            dx, dy = xx[rows, cols] - cx[k], yy[rows, cols] - cy[k]
            u = (c * dx + s * dy) / a
            v = (-s * dx + c * dy) / b
            r2 = u * u + v * v
            # A smooth dent (raised-cosine profile) with a small rim of displaced sand.
            inside = r2 < 1.0
            dent = np.where(inside, 0.5 * (1 + np.cos(np.pi * np.sqrt(r2))), 0.0)
            rim = np.where((r2 >= 1.0) & (r2 < 1.69), np.sin(np.pi * (np.sqrt(r2) - 1) / 0.3), 0)
            heights[rows, cols] -= depth[k] * dent
            heights[rows, cols] += 0.25 * depth[k] * np.clip(rim, 0, None)

    # Small irregularities: white noise smoothed by a Gaussian kernel of the correlation length.
    if config.roughness_m > 0:
        noise = rng.standard_normal((nrow, ncol))
        sigma_cells = max(config.roughness_length_m / config.cell_m, 0.5)
        smooth = _gaussian_smooth(noise, sigma_cells)
        smooth *= config.roughness_m / max(smooth.std(), 1e-12)
        heights += smooth

    sx = (x[-1] - x[0]) / 2
    sy = (y[-1] - y[0]) / 2
    return Heightfield(heights=heights, centre=((x[0] + x[-1]) / 2, 0.0), size_xy=(sx, sy))


def _gaussian_smooth(a: np.ndarray, sigma: float) -> np.ndarray:
    """Separable Gaussian smoothing with reflecting edges (sigma in cells).

    Each pass is one ``np.convolve`` over the lines laid end to end, each padded by reflection:
    every output is the dot product of the same kernel with the same samples as a convolution
    line by line, so the result is that one's bit for bit, at a small part of its cost."""
    half = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    k /= k.sum()

    def along_rows(b: np.ndarray) -> np.ndarray:
        padded = np.pad(b, ((0, 0), (half, half)), "reflect")
        flat = np.zeros(padded.size)
        flat[:padded.size - 2 * half] = np.convolve(padded.ravel(), k, "valid")
        return flat.reshape(padded.shape)[:, :b.shape[1]]  # row i's outputs start at i * width

    # laid out as line-by-line smoothing along the columns leaves it (Fortran order), so that
    # sums over it (the roughness's scale, below) add in the same order
    return np.ascontiguousarray(along_rows(along_rows(a).T)).T
