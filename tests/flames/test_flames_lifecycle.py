"""Flame length over a life (clamped quadratic), detachment statistics."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from usdfire.flames.lifecycle import attached_length, detach_ages, flame_length, vary


def test_clamped_quadratic_zero_at_birth_and_death_peak_mid_life():
    T, peak = 1.3, 0.25
    a = np.linspace(0.0, T, 1001)
    l = attached_length(a, T, peak)
    assert l[0] == 0.0 and l[-1] == pytest.approx(0.0, abs=1e-15)
    assert l[500] == pytest.approx(peak, rel=1e-12)
    assert np.argmax(l) == 500
    # closed form peak*(1 - (2a/T - 1)^2), symmetric about T/2
    assert np.allclose(l, peak * (1 - (2 * a / T - 1) ** 2), atol=1e-15)
    assert np.allclose(l, l[::-1], atol=1e-12)
    assert np.all(attached_length(np.array([-0.1, T + 1e-9, 5.0]), T, peak) == 0.0)


def test_plateau_holds_the_peak_between_the_halves():
    T, P, peak = 1.0, 3.0, 0.1
    assert attached_length(0.25, T, peak, P) == pytest.approx(0.75 * peak)
    assert attached_length(np.array([0.5, 1.0, 2.0, 3.5]), T, peak, P) == pytest.approx(peak)
    assert attached_length(3.75, T, peak, P) == pytest.approx(0.75 * peak)
    assert attached_length(T + P, T, peak, P) == pytest.approx(0.0, abs=1e-15)


def test_detached_flame_shrinks_monotonically_to_zero_at_end_of_life():
    T, peak, ad = 1.0, 0.2, 0.3
    a = np.linspace(0.0, T, 401)
    l = flame_length(a, np.full_like(a, T), np.full_like(a, peak), np.zeros_like(a), np.full_like(a, ad))
    before = a <= ad
    assert np.allclose(l[before], attached_length(a[before], T, peak))
    assert np.all(np.diff(l[~before]) <= 1e-15)
    assert l[-1] == pytest.approx(0.0, abs=1e-15)
    assert l[~before][0] == pytest.approx(attached_length(ad, T, peak), rel=1e-2)


def test_detach_waiting_times_are_exponential():
    # Kolmogorov-Smirnov against Exp(rate): with 5000 samples a correct sampler
    # fails at the 1e-3 level one time in a thousand; a wrong mean (e.g. using
    # the rate as the scale) gives p ~ 0.
    rate = 0.4
    x = detach_ages(np.random.default_rng(0), 5000, rate)
    assert stats.kstest(x, "expon", args=(0, 1 / rate)).pvalue > 1e-3
    assert np.all(np.isinf(detach_ages(np.random.default_rng(0), 3, 0.0)))


def test_variation_is_plus_minus_twenty_percent():
    life, peak = vary(np.random.default_rng(1), 20000, 2.0, 0.5)
    assert life.min() >= 1.6 and life.max() <= 2.4 and peak.min() >= 0.4 and peak.max() <= 0.6
    # a uniform on +-20% has mean 1 and sd 0.4/sqrt(12); 20000 samples: sd of mean 8e-4
    assert life.mean() == pytest.approx(2.0, rel=5e-3)
    assert np.std(peak / 0.5) == pytest.approx(0.4 / np.sqrt(12), rel=0.03)
