"""Property tests of the odometry rules (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import odometry.dead_reckoning as dead_reckoning_module
import odometry.rules as rules_module
from odometry.dead_reckoning import dead_reckon
from odometry.log import from_arrays
from odometry.rules import RULES

SETTINGS = settings(max_examples=100, deadline=None)


@st.composite
def logs(draw, agreeing=False):
    """A finite log: 1-3 encoders per side, 0-25 intervals, any counts, periods and rates."""
    m = draw(st.integers(0, 25))
    sides = []
    for _ in range(2):
        k = draw(st.integers(1, 3))
        if agreeing:
            # Every encoder within one pulse of its partners: base + {0, 1}.
            base = draw(hnp.arrays(np.int64, (m, 1), elements=st.integers(-(10**6), 10**6)))
            extra = draw(hnp.arrays(np.int64, (m, k), elements=st.integers(0, 1)))
            per_interval = base + extra
        else:
            per_interval = draw(hnp.arrays(np.int64, (m, k), elements=st.integers(-(10**6), 10**6)))
        start = draw(hnp.arrays(np.int64, (1, k), elements=st.integers(-(10**9), 10**9)))
        sides.append(np.cumsum(np.vstack([start, per_interval]), axis=0))
    dt = draw(hnp.arrays(np.float64, m, elements=st.floats(1e-4, 10.0)))
    gyro = draw(hnp.arrays(np.float64, m + 1, elements=st.floats(-50.0, 50.0)))
    t0 = draw(st.floats(-1e3, 1e3))
    t = t0 + np.concatenate([[0.0], np.cumsum(dt)])
    if m and not (np.diff(t) > 0).all():  # a period lost to rounding: nudge it
        t = t0 + np.arange(m + 1, dtype=np.float64)
    return from_arrays(t, gyro, sides[0], sides[1])


parameters = st.tuples(
    st.floats(1e-6, 1.0),  # metres per count
    st.floats(0.05, 5.0),  # track width, m
    st.floats(0.0, 1.0),  # correction, counts
)


@SETTINGS
@given(logs(), parameters)
def test_no_finite_log_makes_a_rule_crash_or_return_nan(log, params):
    m_pc, b, c = params
    for name, rule in RULES.items():
        inc = rule(log, m_pc, b, correction=c)
        for a in inc:
            assert a.shape == (log.n_intervals,), name
            assert np.isfinite(a).all(), name
        pose = dead_reckon(inc)
        assert pose.shape == (log.n_intervals + 1, 3)
        assert np.isfinite(pose).all(), name


@SETTINGS
@given(logs(agreeing=True), parameters)
def test_rules_agree_when_no_encoder_disagrees_by_more_than_one_pulse(log, params):
    m_pc, b, _ = params
    base = RULES["baseline"](log, m_pc, b)
    for name in ("er1", "er2"):
        inc = RULES[name](log, m_pc, b)
        for got, want in zip(inc, base, strict=True):
            np.testing.assert_array_equal(got, want, err_msg=name)
    gyro = RULES["gyro-heading"](log, m_pc, b)
    np.testing.assert_array_equal(gyro.d_left, base.d_left)
    np.testing.assert_array_equal(gyro.d_right, base.d_right)
    np.testing.assert_array_equal(dead_reckon(RULES["er2"](log, m_pc, b)), dead_reckon(base))

    # Fewest Pulses with c = 0.5 reads the middle of the side's range, (min + max) / 2: the
    # smaller of n, n + 1 plus half a pulse in the direction of motion. That is the mean only
    # for two encoders (or when all agree); with three it differs from the mean by < 1/2 pulse.
    fewest = RULES["fewest"](log, m_pc, b, correction=0.5)
    for side, d in (("left", fewest.d_left), ("right", fewest.d_right)):
        counts = np.diff(getattr(log, side), axis=0)
        middle = (counts.min(axis=1) + counts.max(axis=1)) / 2
        np.testing.assert_array_equal(d, middle * m_pc)
        if counts.shape[1] <= 2:
            np.testing.assert_array_equal(d, getattr(base, "d_" + side))
        else:
            assert (np.abs(d - getattr(base, "d_" + side)) < 0.5 * m_pc).all()


@SETTINGS
@given(logs(), parameters)
def test_reversing_every_count_mirrors_the_displacements(log, params):
    # Driving the same log backwards (all counts and the gyro negated) negates every increment.
    m_pc, b, c = params
    mirrored = from_arrays(log.t, -log.gyro_z, -log.left, -log.right)
    for name, rule in RULES.items():
        forward = rule(log, m_pc, b, correction=c)
        backward = rule(mirrored, m_pc, b, correction=c)
        for f, r in zip(forward, backward, strict=True):
            np.testing.assert_allclose(r, -f, rtol=1e-12, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("block", [1, 7, 64])
def test_blocked_evaluation_equals_one_block(monkeypatch, block):
    # Rules and dead reckoning run over blocks of intervals; the block edges must not show.
    rng = np.random.default_rng(11)
    m = 500
    counts = [np.cumsum(rng.integers(-3, 15, (m + 1, k)), axis=0) for k in (2, 3)]
    log = from_arrays(np.arange(m + 1) * 0.01, rng.normal(0, 1, m + 1), *counts)
    whole = {name: rule(log, 1e-3, 0.5) for name, rule in RULES.items()}
    poses = {name: dead_reckon(inc) for name, inc in whole.items()}
    monkeypatch.setattr(rules_module, "BLOCK", block)
    monkeypatch.setattr(dead_reckoning_module, "BLOCK", block)
    for name, rule in RULES.items():
        inc = rule(log, 1e-3, 0.5)
        for got, want in zip(inc, whole[name], strict=True):
            np.testing.assert_array_equal(got, want, err_msg=name)
        np.testing.assert_allclose(dead_reckon(inc), poses[name], rtol=1e-12, atol=1e-15)
