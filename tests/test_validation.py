"""mpscupy.validation: the shared measurements, on inputs with known answers."""

import math

import numpy as np
import pytest

from mpscupy.validation import outline_ratio, reference
from mpscupy.validation.droplet import RADIUS, n2_period


def test_reference_tables_ship_with_the_package():
    ko = reference("dam_break_koshizuka_oka_1996.csv")
    mm = reference("dam_break_height_martin_moyce_1952.csv")
    ps = reference("dam_break_front_pysph_edac.csv")
    assert ko.shape[1] == mm.shape[1] == 2 and len(ko) > 5 and len(mm) > 5
    # the independent code: 7 times at a/20 and a/40; its a/40 column is a + dx wide, and the
    # width-corrected front at T = 1.153 is 1.738 (docs/results/validation.md)
    a40 = ps[ps[:, 0] == 40]
    assert len(a40) == 7
    k = int(np.argmin(abs(a40[:, 2] - 1.153)))
    assert a40[k, 3] - (a40[k, 1] - 1.0) == pytest.approx(1.738, abs=1e-9)


def test_outline_ratio_of_circle_and_ellipse():
    # 2D: a dense ring of radius 10 has max/min radius 1; an ellipse with semi-axes 12, 10 has 1.2
    th = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    ring = np.stack([np.cos(th), np.sin(th)], axis=1) * 10.0
    assert outline_ratio(ring, 10.0) == pytest.approx(1.0, abs=1e-12)
    ell = np.stack([12.0 * np.cos(th), 10.0 * np.sin(th)], axis=1)
    # (the outermost point of the sector at the minor axis lies a little beyond 10)
    assert outline_ratio(ell, 10.0) == pytest.approx(1.2, rel=5e-3)
    # interior particles do not change the outline
    fill = ring[:, None, :] * np.linspace(0.1, 1.0, 5)[None, :, None]
    assert outline_ratio(fill.reshape(-1, 2), 10.0) == pytest.approx(1.0, abs=1e-12)


def test_drop_period_is_rayleigh_and_lamb():
    # omega^2 = 6 sigma/(rho R^3) in 2D (Rayleigh), 8 sigma/(rho R^3) in 3D (Lamb)
    sigma, rho = 0.073, 998.2
    assert n2_period(2, sigma, rho, RADIUS) == pytest.approx(9.485e-3, rel=1e-3)
    assert n2_period(3, sigma, rho, RADIUS) == pytest.approx(
        2 * math.pi / math.sqrt(8 * sigma / (rho * RADIUS**3)), rel=1e-12
    )


def test_dam_break_jitter_moves_the_start_and_is_recorded():
    """measure(jitter=...) starts from positions moved by round-off-sized noise: the run differs
    from the unjittered one (the splash amplifies it) yet stays a dam break, and the summary
    records the jitter and the seed; the same seed gives the same run."""
    from mpscupy.validation.dam_break import measure

    plain = measure(resolution=8, every=2)
    a = measure(resolution=8, every=2, jitter=1e-3, seed=1)
    b = measure(resolution=8, every=2, jitter=1e-3, seed=1)
    assert (a["jitter"], a["seed"], plain["jitter"]) == (1e-3, 1, 0.0)
    assert a["series_Z"] == b["series_Z"]
    assert a["series_Z"] != plain["series_Z"]
    assert abs(a["front_rms_rel_vs_pysph"] - plain["front_rms_rel_vs_pysph"]) < 0.1
