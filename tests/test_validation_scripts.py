"""The measurements of the validation (mpscupy.validation), on signals with known answers."""

import numpy as np
import pytest

from mpscupy.validation import maxima_period
from mpscupy.validation.droplet import block_sem, equimolar_radius, fit_period


@pytest.mark.parametrize("periods", [2.2, 3.0, 4.0])
def test_maxima_period_of_a_noisy_damped_oscillation(periods):
    """A drop's x-extent: starts at a crest (t = 0), decays, carries the jitter of single surface
    particles (spikes of a third of the amplitude near the crests). The period comes out to 1%,
    the start is not taken as a maximum, and no crest is counted twice."""
    T = 1.0
    t = np.linspace(0.0, periods * T, 3000)
    y = 1.0 + 0.2 * np.exp(-0.1 * t) * np.cos(2 * np.pi * t / T)
    rng = np.random.default_rng(0)
    y = y + rng.normal(0.0, 0.005, t.size)
    crest = np.isclose(t % T, 0.9 * T, atol=0.01)  # a spike just before each crest
    y[crest] += 0.07
    per, peaks = maxima_period(t, y)
    assert per == pytest.approx(T, rel=0.01)
    # one maximum per interior crest (1, 2, ... T; the spikes pull them ahead by < 0.1 T), none at
    # the start or at a crest that the end of the record cuts
    inner = [k for k in range(1, int(np.ceil(periods))) if k + 0.1 < periods]
    assert len(peaks) == len(inner)
    np.testing.assert_allclose(peaks, inner, atol=0.1)


def test_fit_period_of_a_damped_oscillation_about_a_drifting_mean():
    """D of a drop: a mean that drifts as the drop settles, a strong decay (to a tenth over three
    periods), noise. The fit recovers period and damping from the whole record."""
    T, g = 0.95, 0.8
    t = np.linspace(0.0, 3.0, 3000)
    y = 0.3 + 0.05 * t + 0.2 * np.exp(-g * t) * np.cos(2 * np.pi * t / T + 0.1)
    y = y + np.random.default_rng(1).normal(0.0, 0.005, t.size)
    fit = fit_period(t, y, 1.0)
    assert fit["period"] == pytest.approx(T, rel=5e-3)
    assert fit["damping"] == pytest.approx(g, rel=5e-2)
    assert fit["residual"] < 0.05
    # less than a period of record: no period
    assert np.isnan(fit_period(t[:900], y[:900], 1.0)["period"])


def test_equimolar_radius_of_lattice_drops():
    """The lattice points within R = 10 l0 are 305, not 100 pi: R_e = 0.985 R, so sigma/R_e is
    1.5% above sigma/R. A ball of n = 4 pi/3 (R/l0)^3 particles has R_e = R."""
    l0 = 0.1
    i, j = np.meshgrid(np.arange(-12, 13), np.arange(-12, 13))
    n = int((np.hypot(i, j) * l0 < 1.0).sum())  # the droplet scene's circle
    assert n == 305
    assert equimolar_radius(n, l0, 2) == pytest.approx(np.sqrt(305 / np.pi) * l0, rel=1e-12)
    assert equimolar_radius(n, l0, 2) == pytest.approx(0.9853, abs=1e-4)
    assert equimolar_radius(4 * np.pi / 3 * 1000, l0, 3) == pytest.approx(1.0, rel=1e-12)


def test_block_sem_sees_the_slow_swing_that_the_samples_own_scatter_hides():
    """A resting drop's pressure: a slow swing (two cycles over the window) under fast noise. The
    samples' own standard error counts 4,000 independent values and comes out ten times too
    small; the block means see the swing. White noise alone gives the plain standard error."""
    t = np.linspace(0.0, 1.0, 4000, endpoint=False)
    swing = 1.0 + 0.06 * np.sin(2 * np.pi * 2 * t + 0.3)
    noisy = swing + np.random.default_rng(2).normal(0.0, 0.02, t.size)
    naive = noisy.std(ddof=1) / np.sqrt(t.size)
    blocks = block_sem(noisy, 4)
    # the four block means of the swing alone, their scatter over sqrt(4)
    exact = np.array([swing[k * 1000 : (k + 1) * 1000].mean() for k in range(4)])
    assert blocks == pytest.approx(exact.std(ddof=1) / 2, rel=0.05)
    assert blocks > 10 * naive
    white = np.random.default_rng(3).normal(0.0, 1.0, 40000)
    assert block_sem(white, 4) == pytest.approx(1 / np.sqrt(40000), rel=0.8)
    assert np.isnan(block_sem(np.ones(3), 4))


def test_drop_samples_start_where_the_config_says():
    """The resting drop's window: half-way through the run unless ``sample_from`` moves it. A
    coarse circle to 0.3 periods, sampled every fifth step: from the start it holds twice the
    samples of its second half."""
    from mpscupy.scenes.droplet import n2_period
    from mpscupy.validation.droplet import DropConfig, run

    half = DropConfig(resolution=6, periods=0.3)
    whole = DropConfig(resolution=6, periods=0.3, sample_from=0.0)
    assert half.window_start == pytest.approx(0.15)
    assert whole.window_start == 0.0
    sim, late, _, _ = run("circle", half, {})
    _, every, _, _ = run("circle", whole, {})
    p = sim.case.params
    T = n2_period(2, p["sigma"], p["rho"], p["R"])
    assert 0.3 * T <= sim.time < 0.302 * T  # to the end, within one step
    assert len(every) == pytest.approx(2 * len(late), abs=2)
    assert len(late) >= 10


def test_drop_jitter_moves_the_start_by_its_seed():
    """The ensemble's jitter: each fluid particle's start moved by N(0, jitter l0), the same for
    the same seed, another for another seed, none without it."""
    from mpscupy.validation.droplet import DropConfig, run

    def start(**kw):
        # the first sample (step 5) is all the test reads: a short run
        cfg = DropConfig(resolution=6, periods=0.03, sample_from=0.0, **kw)
        return run("circle", cfg, {})[1][0]["position"]

    plain, one, again, two = (
        start(),
        start(jitter=1e-3, seed=1),
        start(jitter=1e-3, seed=1),
        start(jitter=1e-3, seed=2),
    )
    l0 = 1e-3 / 6
    np.testing.assert_array_equal(one, again)
    assert 0.3e-3 * l0 < np.abs(one - plain).mean() < 3e-3 * l0
    assert np.abs(two - one).mean() > 0.3e-3 * l0
