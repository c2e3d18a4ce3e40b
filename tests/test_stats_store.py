"""Wilson intervals against published values; the trial store survives torn writes."""


import numpy as np
import pytest

from roversim.errors import ConfigError
from roversim.experiments.store import TrialStore, read_trials
from roversim.stats import mean_interval, wilson_interval


@pytest.mark.parametrize("k,n,lo,hi", [
    (0, 10, 0.0, 0.2775),     # Brown, Cai & DasGupta 2001 style reference values
    (5, 10, 0.2366, 0.7634),
    (10, 10, 0.7225, 1.0),
    (81, 263, 0.2553, 0.3662),  # Newcombe 1998, Statistics in Medicine 17:857, example
])
def test_wilson_interval_reference_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=6e-4) and b == pytest.approx(hi, abs=6e-4)


def test_wilson_interval_ends_exactly_at_the_bounds_of_a_rate():
    """0 of n starts at 0 and n of n ends at 1, not at a rounding error beside them (0 of 16
    gave a lower bound of 5.55e-17); the other ends are the closed form z^2 / (n + z^2)."""
    from roversim.stats import Z95

    for n in (1, 16, 1000, 12345):
        u = Z95 ** 2 / (n + Z95 ** 2)
        assert wilson_interval(0, n)[0] == 0.0 and wilson_interval(n, n)[1] == 1.0
        assert wilson_interval(0, n)[1] == pytest.approx(u, rel=1e-12)
        assert wilson_interval(n, n)[0] == pytest.approx(1 - u, rel=1e-12)


def test_wilson_interval_coverage_by_simulation():
    rng = np.random.default_rng(0)
    p, n = 0.1, 50
    k = rng.binomial(n, p, 20000)
    cover = np.mean([(lambda ab: ab[0] <= p <= ab[1])(wilson_interval(int(x), n)) for x in k])
    assert 0.93 <= cover <= 0.97


def test_t_interval_is_cut_to_the_quantity_s_range_and_only_there():
    """Two drives' fractions 0.66 and 1.0: Student's t (12.71 at one degree of freedom) gives
    0.83 -/+ 12.71 * 0.24 / sqrt(2), cut to [0, 1]; unbounded it is the closed form."""
    from roversim.stats import t_interval

    m, lo, hi = t_interval([0.66, 1.0])
    half = 12.706204736 * np.std([0.66, 1.0], ddof=1) / np.sqrt(2)
    assert m == pytest.approx(0.83) and (lo, hi) == pytest.approx((0.83 - half, 0.83 + half))
    assert t_interval([0.66, 1.0], bounds=(0.0, 1.0)) == pytest.approx((0.83, 0.0, 1.0))
    assert t_interval([0.4, 0.5, 0.6], bounds=(0.0, 1.0)) == pytest.approx(t_interval([0.4, 0.5, 0.6]))
    assert np.isnan(t_interval([0.5], bounds=(0.0, 1.0))[1])


def test_mean_interval():
    m, lo, hi = mean_interval([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5 and lo < 2.5 < hi
    assert hi - m == pytest.approx(1.959964 * np.std([1, 2, 3, 4], ddof=1) / 2)


def test_store_resumes_and_drops_a_torn_line(tmp_path):
    cols = ["trial_id", "a", "b"]
    path = tmp_path / "trials.csv"
    with TrialStore(path, cols) as st:
        st.append({"trial_id": 0, "a": 1.5, "b": "x"})
        st.append({"trial_id": 1, "a": float("nan"), "b": "y,z"})
    with open(path, "ab") as f:  # a killed writer's half line
        f.write(b"2,3.25")
    st = TrialStore(path, cols).open()
    assert st.done == {0, 1}
    st.append({"trial_id": 2, "a": 2.0, "b": "w"})
    st.close()
    rows = read_trials(path)
    assert [r["trial_id"] for r in rows] == ["0", "1", "2"]
    assert rows[1]["b"] == "y,z" and rows[1]["a"] == "nan"


def test_store_refuses_another_studys_file(tmp_path):
    path = tmp_path / "trials.csv"
    with TrialStore(path, ["trial_id", "a"]) as st:
        st.append({"trial_id": 0, "a": 1})
    with pytest.raises(ConfigError):
        TrialStore(path, ["trial_id", "b"]).open()


def test_cluster_interval_against_binomial_limits():
    """One trial per cluster: the bootstrap matches the Wilson interval; outcomes shared inside
    clusters of 50: it matches the Wilson interval of the 100 clusters, not of the 5,000 trials."""
    import numpy as np

    from roversim.stats import cluster_interval, wilson_interval

    rng = np.random.default_rng(3)
    flags = rng.random(2000) < 0.3
    lo, hi = cluster_interval(flags, range(2000), np.random.default_rng(1))
    wlo, whi = wilson_interval(int(flags.sum()), 2000)
    assert abs(lo - wlo) < 0.006 and abs(hi - whi) < 0.006
    station_ok = rng.random(100) < 0.3
    flags = np.repeat(station_ok, 50)
    lo, hi = cluster_interval(flags, np.repeat(np.arange(100), 50), np.random.default_rng(2))
    k = int(station_ok.sum())
    wlo, whi = wilson_interval(k, 100)
    assert abs((hi - lo) - (whi - wlo)) < 0.03
    tlo, thi = wilson_interval(50 * k, 5000)
    assert (hi - lo) > 4 * (thi - tlo)


def _clustered(rng, stations=50, errors=20, shift=0.0, shared=False):
    """Paired outcomes of two treatments on clustered trials: station s succeeds with p_s
    (uniform 0.2-0.8) under a and p_s - shift under b; ``shared`` draws both from one uniform
    (positively correlated pairs), otherwise independently given the station."""
    import numpy as np

    p = np.repeat(rng.uniform(0.2, 0.8, stations), errors)
    u = rng.random(p.size)
    a = u < p
    b = (u if shared else rng.random(p.size)) < p - shift
    return a, b, np.repeat(np.arange(stations), errors)


def test_paired_difference_covers_zero_at_the_nominal_rate_for_identical_treatments():
    """Two treatments with the same success law on every station (two identical shapes): the
    95 % interval of the paired difference contains 0 in about 95 % of repeated studies."""
    import numpy as np

    from roversim.stats import paired_cluster_difference

    rng = np.random.default_rng(11)
    hits = 0
    reps = 300
    for k in range(reps):
        a, b, st = _clustered(rng)
        _, lo, hi = paired_cluster_difference(a, b, st, np.random.default_rng(k), n_boot=1000)
        hits += lo <= 0.0 <= hi
    # binomial sd of the coverage over 300 studies is 1.3 points; the percentile bootstrap
    # with 50 clusters runs about a point under nominal
    assert 0.90 <= hits / reps <= 0.99


def test_paired_difference_covers_a_known_difference_and_pairing_narrows_it():
    import numpy as np

    from roversim.stats import cluster_interval, paired_cluster_difference

    rng = np.random.default_rng(12)
    hits, narrower = 0, 0
    reps = 200
    for k in range(reps):
        a, b, st = _clustered(rng, shift=0.1, shared=True)
        d, lo, hi = paired_cluster_difference(a, b, st, np.random.default_rng(k), n_boot=1000)
        hits += lo <= 0.1 <= hi
        alo, ahi = cluster_interval(a, st, np.random.default_rng(k))
        blo, bhi = cluster_interval(b, st, np.random.default_rng(k + 1000))
        narrower += (hi - lo) < 0.5 * ((ahi - alo) + (bhi - blo))
        assert d == (a.sum() - b.sum()) / a.size
    assert 0.90 <= hits / reps <= 0.99
    assert narrower == reps  # shared stations cancel in the paired difference


def test_paired_difference_of_identical_outcomes_is_zero_with_an_interval_of_some_width():
    """Where the two treatments decide every trial alike the bootstrap has nothing to resample
    (it gave 0 .. 0); the interval is Newcombe's: 0 of 16 against 0 of 16 spans minus to plus
    Wilson's upper bound of 0 of 16, z^2 / (16 + z^2) in closed form, and identical mixed
    outcomes keep a narrow interval around 0."""
    import numpy as np

    from roversim.stats import Z95, newcombe_paired_interval, paired_cluster_difference

    st = np.repeat(np.arange(4), 4)
    u = Z95 ** 2 / (16 + Z95 ** 2)
    d, lo, hi = paired_cluster_difference([0] * 16, [0] * 16, st, np.random.default_rng(0))
    assert d == 0.0 and lo == pytest.approx(-u, abs=1e-12) and hi == pytest.approx(u, abs=1e-12)
    assert newcombe_paired_interval([1] * 16, [1] * 16) == pytest.approx((-u, u), abs=1e-12)
    a, _, st = _clustered(np.random.default_rng(13))
    d, lo, hi = paired_cluster_difference(a, a, st, np.random.default_rng(0))
    assert d == 0.0 and lo < 0.0 < hi and hi - lo < 0.1


def test_newcombe_paired_interval_holds_its_coverage_on_independent_pairs():
    """Pairs drawn independently with correlated outcomes (a shared latent draw): the 95 %
    interval covers the true difference in at least 93 % of 2,000 studies of 40 pairs, at a
    difference of 0 and of 0.15 (Newcombe 1998 reports method 10 close to nominal at such n)."""
    import numpy as np

    from roversim.stats import newcombe_paired_interval

    rng = np.random.default_rng(21)
    for pa, pb in ((0.5, 0.5), (0.8, 0.65)):
        hits, reps = 0, 2000
        for _ in range(reps):
            u = rng.uniform(size=40)
            v = np.where(rng.uniform(size=40) < 0.6, u, rng.uniform(size=40))  # correlated
            lo, hi = newcombe_paired_interval(u < pa, v < pb)
            hits += lo <= pa - pb <= hi
        assert 0.93 <= hits / reps <= 0.99


def test_cluster_labels_of_different_kinds_stay_apart_and_numbers_are_one():
    """Two perfectly correlated clusters of two trials, one all successes and one all
    failures: a replicate draws the same cluster twice half of the time, so the 95 % interval
    spans 0 to 1. Labelled ``1`` and ``"1"`` they are still two clusters (merged as text they
    were one, and the interval collapsed to 0.5); ``1``, ``1.0`` and ``np.int64(1)`` are one."""
    from roversim.stats import cluster_interval

    flags = [1, 1, 0, 0]
    assert cluster_interval(flags, [1, 1, "1", "1"], np.random.default_rng(0)) == (0.0, 1.0)
    assert (cluster_interval(flags, [1.0, np.int64(1), 2, np.float64(2.0)], np.random.default_rng(0))
            == cluster_interval(flags, [1, 1, 2, 2], np.random.default_rng(0)) == (0.0, 1.0))
    assert cluster_interval(flags, [0, 0, 0, 0], np.random.default_rng(0)) == (0.5, 0.5)


def test_the_station_interval_is_never_narrower_than_wilson():
    """Thirty successes in thirty trials on three stations: the bootstrap cannot vary (every
    station 100 %), Wilson's 88.6-100 % is the interval; with outcomes shared inside stations
    (two stations all right, two all wrong) the bootstrap is the wider one and is kept."""
    from roversim.stats import cluster_interval, station_interval, wilson_interval

    st = np.repeat([0, 1, 2], 10)
    assert cluster_interval([1] * 30, st, np.random.default_rng(0)) == (1.0, 1.0)
    assert station_interval([1] * 30, st, np.random.default_rng(0)) == pytest.approx(
        wilson_interval(30, 30))
    flags, st = [1] * 20 + [0] * 20, np.repeat([0, 1, 2, 3], 10)
    boot = cluster_interval(flags, st, np.random.default_rng(1))
    lo, hi = wilson_interval(20, 40)
    assert boot[0] < lo and boot[1] > hi
    assert station_interval(flags, st, np.random.default_rng(1)) == boot
