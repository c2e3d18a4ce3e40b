"""Size-frequency laws against the published numbers: the in-situ fits of Li et al. 2017 (the
Surveyor counts of Shoemaker & Morris 1969/1970), Golombek et al. 2003 and NASA Ames synthterrain."""

import math

import numpy as np
import pytest

from roversim.config import load_scenario
from roversim.terrain.field import generate_field
from roversim.terrain.sfd import PRESETS, law_for, sample_diameters


@pytest.mark.parametrize("site,n01,n05,n1", [
    ("surveyor_i", 0.19, 0.0054, 0.0011),
    ("surveyor_iii", 0.23, 0.0036, 0.0006),
    ("surveyor_vi", 0.094, 0.0011, 0.00016),
    ("surveyor_vii", 1.05, 0.018, 0.0031),
    ("change3", 0.20, 0.010, 0.0028),
])
def test_presets_match_published_table(site, n01, n05, n1):
    law = PRESETS[site]
    got = law.cumulative(np.array([0.1, 0.5, 1.0]))
    np.testing.assert_allclose(got, [n01, n05, n1], rtol=0.06)


@pytest.mark.parametrize("k,n01,n1", [(0.07, 1.38, 1.2e-3), (0.19, 3.19, 0.011)])
def test_golombek_cumulative_matches_reference(k, n01, n1):
    law = law_for("golombek", golombek_k=k)
    np.testing.assert_allclose(law.cumulative(np.array([0.1, 1.0])), [n01, n1], rtol=0.02)


def test_golombek_number_is_consistent_with_its_area_law():
    """dN/dD integrated against the footprint area pi D^2 / 4 gives F_k(D) = k exp(-q D)."""
    k = 0.1
    law = law_for("golombek", golombek_k=k)
    q = 1.79 + 0.152 / k
    D = np.geomspace(0.01, 20.0, 20001)
    dN = -np.gradient(law.cumulative(D), D)
    def area_above(d0):
        return np.trapezoid((np.pi * D ** 2 / 4 * dN)[D >= d0], D[D >= d0])

    for d0 in (0.2, 0.5, 1.0):
        assert area_above(d0) == pytest.approx(k * math.exp(-q * d0), rel=0.02)


def test_default_field_counts_within_three_poisson_sigma():
    scen = load_scenario(None)
    t = scen.terrain
    area = t.area_m[0] * t.area_m[1]
    law = PRESETS["surveyor_vii"]
    for seed in range(6):
        field = generate_field(t, seed)
        for d in (0.1, 0.2, 0.5, 1.0):
            expected = law.expected_count(area, d, t.max_diameter_m)
            got = int((field.diameter >= d).sum())
            assert abs(got - expected) <= 3 * math.sqrt(expected), (seed, d, got, expected)


def test_diameters_follow_the_truncated_power_law():
    """Kolmogorov-Smirnov against the analytic truncated CDF (independent of the sampler)."""
    from scipy import stats

    law = PRESETS["surveyor_vii"]
    d = sample_diameters(law, 5000.0, 0.1, 2.0, np.random.default_rng(4))
    a, b, g = 0.1, 2.0, law.gamma
    def cdf(x):
        return (a ** g - np.clip(x, a, b) ** g) / (a ** g - b ** g)

    assert stats.kstest(d, cdf).pvalue > 0.01
    assert d.min() >= 0.1 and d.max() < 2.0


def test_going_past_two_metres_warns():
    with pytest.warns(UserWarning, match="2.0 m"):
        sample_diameters(PRESETS["surveyor_vii"], 100.0, 0.1, 3.0, np.random.default_rng(0))


def test_user_power_law():
    scen = load_scenario(None, {"terrain.site": "power_law", "terrain.power_law_K_per_m2": 0.002,
                                "terrain.power_law_gamma": -2.0, "terrain.area_m": [50, 50]})
    field = generate_field(scen.terrain, 1)
    expected = 2500 * 0.002 * (0.1 ** -2 - 2.0 ** -2)
    assert abs(len(field) - expected) <= 3 * math.sqrt(expected)
