import numpy as np
import pytest
from scipy import signal

from kpwork import filters


def test_butterworth_reproduces_seed_002_eq_5_2_to_4_decimals():
    b, a = filters.butterworth(2, 0.7, 5.0)
    assert np.abs(b - filters.EQ_5_2_B).max() <= 5e-5
    assert np.abs(a - filters.EQ_5_2_A).max() <= 5e-5
    # and a different design does not (the test can fail)
    b1, a1 = filters.butterworth(2, 1.0, 5.0)
    assert np.abs(a1 - filters.EQ_5_2_A).max() > 1e-2


@pytest.mark.parametrize("order, cutoff, fs", [(0, 0.7, 5), (2, 2.5, 5), (2, 0.0, 5)])
def test_bad_designs_are_refused(order, cutoff, fs):
    with pytest.raises(ValueError, match="cutoff_hz"):
        filters.butterworth(order, cutoff, fs)


def test_causal_filter_has_unit_dc_gain_no_startup_transient_and_uses_only_the_past():
    b, a = filters.butterworth()
    x = np.full((50, 3), 0.7)
    np.testing.assert_allclose(filters.filter_causal(x, b, a), x, atol=1e-12)
    rng = np.random.default_rng(0)
    y = rng.normal(size=100)
    y2 = y.copy()
    y2[60:] += 5.0  # changing the future must not change the past
    np.testing.assert_allclose(
        filters.filter_causal(y, b, a)[:60], filters.filter_causal(y2, b, a)[:60]
    )


def test_measured_delay_matches_group_delay_on_a_slow_sine():
    b, a = filters.butterworth()
    fs = 5.0
    t = np.arange(600) / fs
    x = np.sin(2 * np.pi * 0.05 * t)
    d = filters.measured_delay_s(x, filters.filter_causal(x, b, a), fs)
    gd = filters.group_delay_s(b, a, fs, 0.05)
    assert abs(d - gd) <= 1 / (fs * 20) + 0.01
    w, gd_ref = signal.group_delay((b, a), w=[0.05], fs=fs)
    assert gd == pytest.approx(gd_ref[0] / fs)
    # a pure 3-sample shift is measured as 0.6 s
    assert filters.measured_delay_s(x[3:], x[:-3], fs) == pytest.approx(0.6, abs=0.011)
