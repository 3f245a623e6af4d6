"""Timing laws: boundary values, monotonicity, limits, derivatives, synchronisation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from matrol.motion.timing import (
    JerkLimited,
    Quintic,
    Trapezoid,
    make_common_timing,
    make_timing,
)

V, A, J = 0.5, 1.0, 5.0
# path lengths covering every case: triangle / trapezoid, and for the double-S
# "neither v nor a reached" (< 2 a^3/j^2 = 0.08), "a only" (< about 0.3), "both"
LENGTHS = [1e-4, 0.01, 0.1, 0.2, 0.25, 0.3, 1.0, 3.0]


def laws(D):
    return [Trapezoid.fit(D, V, A), Quintic.fit(D, V, A, J), JerkLimited.fit(D, V, A, J)]


def profile(law, n=4001):
    t = np.linspace(0.0, law.duration, n)
    return t, np.array([law.sample(x) for x in t]).T


@pytest.mark.parametrize("D", LENGTHS)
def test_boundaries_monotone_and_limits(D):
    for law in laws(D):
        t, (s, sd, sdd) = profile(law)
        assert law.sample(0.0) == (0.0, 0.0, 0.0)
        assert law.sample(law.duration) == (1.0, 0.0, 0.0)
        assert law.sample(-1.0) == (0.0, 0.0, 0.0)
        assert law.sample(law.duration + 1.0) == (1.0, 0.0, 0.0)
        assert np.all(np.diff(s) >= -1e-15) and np.all(sd >= -1e-12)
        assert np.all((s >= 0.0) & (s <= 1.0 + 1e-15))
        assert D * sd.max() <= V * (1 + 1e-9)
        assert D * np.abs(sdd).max() <= A * (1 + 1e-9)


@pytest.mark.parametrize("D", LENGTHS)
def test_smooth_laws_respect_jerk(D):
    for law in laws(D)[1:]:
        t, (s, sd, sdd) = profile(law, 20001)
        # sample() pins sdd = 0 at both ends, so this also checks smooth start and stop
        assert D * np.abs(np.diff(sdd) / np.diff(t)).max() <= J * (1 + 1e-6)


@pytest.mark.parametrize("D", LENGTHS)
def test_derivatives_match_finite_differences(D):
    for law in laws(D):
        T = law.duration
        h = 1e-7 * T
        for t in np.linspace(0.01 * T, 0.99 * T, 37):
            (s0, sd0, sdd0), (s1, sd1, sdd1) = law.sample(t - h), law.sample(t + h)
            _, sd, sdd = law.sample(t)
            assert (s1 - s0) / (2 * h) == pytest.approx(sd, rel=1e-5, abs=1e-6 / T)
            if sdd0 == sdd1 or not isinstance(law, Trapezoid):  # the trapezoid's sdd jumps
                assert (sd1 - sd0) / (2 * h) == pytest.approx(sdd, rel=1e-4, abs=1e-4 / T**2)


def test_trapezoid_duration_formula_is_exact():
    D, v, a = 1.0, 0.5, 1.0
    assert Trapezoid.fit(D, v, a).duration == pytest.approx(D / v + v / a, rel=1e-15)
    D = 0.1  # < v^2 / a: triangle
    assert Trapezoid.fit(D, v, a).duration == pytest.approx(2 * math.sqrt(D / a), rel=1e-15)
    # the boundary case is continuous
    D = v * v / a
    assert Trapezoid.fit(D, v, a).duration == pytest.approx(2 * math.sqrt(D / a), rel=1e-12)


def test_trapezoid_reaches_its_limits():
    law = Trapezoid.fit(1.0, V, A)
    _, (s, sd, sdd) = profile(law)
    assert sd.max() == pytest.approx(V)
    assert np.abs(sdd).max() == pytest.approx(A)


def test_quintic_duration_is_the_tightest_limit():
    D = 1.0
    law = Quintic.fit(D, V, A)
    assert law.duration == pytest.approx(max(1.875 * D / V, math.sqrt(5.7735 * D / A)), rel=1e-4)
    _, (s, sd, sdd) = profile(law)
    assert sd.max() == pytest.approx(V, rel=1e-6)
    # where acceleration binds, its peak is at the limit
    law = Quintic.fit(D, 100.0, A)
    _, (_, _, sdd) = profile(law, 40001)
    assert np.abs(sdd).max() == pytest.approx(A, rel=1e-5)


def test_jerk_limited_cases_and_known_duration():
    # both limits reached: T = D/v + v/a + a/j
    law = JerkLimited.fit(1.0, V, A, J)
    assert law.t_v > 0 and law.t_a > 2 * law.t_j
    assert law.duration == pytest.approx(1.0 / V + V / A + A / J, rel=1e-12)
    # a reached, v not
    law = JerkLimited.fit(0.2, V, A, J)
    assert law.t_v == 0.0 and law.t_a > 2 * law.t_j
    # neither: T = 4 (D / 2j)^(1/3)
    law = JerkLimited.fit(0.01, V, A, J)
    assert law.t_v == 0.0 and law.t_a == pytest.approx(2 * law.t_j)
    assert law.duration == pytest.approx(4 * (0.01 / (2 * J)) ** (1 / 3))


@settings(max_examples=60, deadline=None)
@given(
    st.floats(1e-3, 5.0),
    st.floats(0.05, 3.0),
    st.floats(0.05, 5.0),
    st.floats(0.5, 50.0),
)
def test_jerk_limited_is_never_slower_than_quintic_and_respects_limits(D, v, a, j):
    law = JerkLimited.fit(D, v, a, j)
    assert law.duration <= Quintic.fit(D, v, a, j).duration + 1e-12
    assert law.duration >= Trapezoid.fit(D, v, a).duration - 1e-12
    t, (s, sd, sdd) = profile(law, 2001)
    assert s[-1] == 1.0 and np.all(np.diff(s) >= -1e-15)
    assert D * sd.max() <= v * (1 + 1e-9) and D * np.abs(sdd).max() <= a * (1 + 1e-9)
    # continuity of s and s_dot at the phase joins
    assert np.abs(np.diff(s)).max() <= sd.max() * t[1] * 1.01 + 1e-12


def test_zero_length_gives_zero_duration():
    for law in laws(0.0):
        assert law.duration == 0.0
        assert law.sample(0.0) == (1.0, 0.0, 0.0)


def test_common_law_respects_every_axis():
    # one axis binds speed, the other acceleration: the common law is slower than either
    axes = [(1.0, 1.0, 1e6, math.inf), (1.0, 1e6, 4.0, math.inf)]
    law = make_common_timing("trapezoid", axes)
    assert law.duration > max(Trapezoid.fit(*ax[:3]).duration for ax in axes)
    assert law.duration == pytest.approx(1.25)
    _, (s, sd, sdd) = profile(law)
    for D, v, a, _ in axes:
        assert D * sd.max() <= v * (1 + 1e-9) and D * np.abs(sdd).max() <= a * (1 + 1e-9)
    # an axis that does not move imposes nothing
    only = make_common_timing("minjerk", [(0.0, 1e-9, 1e-9, 1e-9), (1.0, V, A, J)])
    assert only.duration == JerkLimited.fit(1.0, V, A, J).duration
    # fit_many of identical axes is the single fit
    assert Trapezoid.fit_many([(1.0, V, A)] * 3).duration == Trapezoid.fit(1.0, V, A).duration


def test_make_timing_kinds_and_errors():
    assert isinstance(make_timing("TRAPEZOID", 1.0, V, A), Trapezoid)
    assert isinstance(make_timing("quintic", 1.0, V, A), Quintic)
    assert isinstance(make_timing("MinJerk", 1.0, V, A, J), JerkLimited)
    with pytest.raises(ValueError, match="unknown trajectory kind"):
        make_timing("cubic", 1.0, V, A)
    with pytest.raises(ValueError, match="jerk"):
        make_timing("minjerk", 1.0, V, A)
    with pytest.raises(ValueError, match="positive"):
        make_timing("trapezoid", 1.0, 0.0, A)
    with pytest.raises(ValueError, match="path length"):
        make_timing("trapezoid", -1.0, V, A)
