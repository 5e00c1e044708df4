"""Notebook 05's stage module: estimates that arrive late (seed 002 §5.5.1), the trajectory
table and metrics beside Tables 4.2-4.5."""

import numpy as np
import pandas as pd
import pytest

from kpwork.stages import pose_recovery as rc


def test_delivered_holds_the_newest_estimate_that_has_arrived():
    x = np.arange(20, dtype=float)[:, None] * np.ones((1, 2))
    d = rc.delivered(x, 1.33, 5.0)  # 6.65 frames: the estimate of frame i - 7 at frame i
    assert np.isnan(d[:7]).all()
    np.testing.assert_array_equal(d[7:], x[:13])
    np.testing.assert_array_equal(rc.delivered(x, 0.0, 5.0), x)  # no latency: itself
    np.testing.assert_array_equal(rc.delivered(x, 1.4, 5.0)[7:], x[:13])  # exactly 7 frames
    assert np.isnan(rc.delivered(x, 10.0, 5.0)).all()  # nothing arrives within the record


def _ramp_run(speed_rad_s, fs=5.0, n=60):
    t = np.arange(n) / fs
    truth = np.stack([speed_rad_s * t, np.zeros(n)], axis=1)
    return rc.Tracked(
        t_s=t,
        truth=truth,
        estimate=truth.copy(),
        filtered=truth.copy(),
        solve_ms=np.ones(n),
        solve_ms_scipy=np.ones(n),
    )


def test_late_estimates_cost_the_speed_times_the_lag():
    # exact estimates of a joint moving at 0.1 rad/s: the late rows err by 0.1 rad/s x 1.4 s
    # (7 frames at 5 Hz) on that joint, nothing on the still one; the others err nothing
    df = rc.tracking_table({1: _ramp_run(0.1)}, 5.0, 1.33)
    rows = df.set_index("signal")
    assert list(rows.index) == ["unfiltered", "filtered", "unfiltered, late", "filtered, late"]
    assert rows.loc["unfiltered", "mae_deg_j1"] == pytest.approx(0.0, abs=1e-12)
    assert rows.loc["unfiltered, late", "mae_deg_j1"] == pytest.approx(np.degrees(0.14))
    assert rows.loc["unfiltered, late", "mae_deg_j2"] == 0.0
    m = rc.trajectory_metrics(df)
    assert m["traj_mae_deg_latency_1joints"] == pytest.approx(np.degrees(0.14) / 2)
    assert m["excavator_traj1_mae_deg_unfiltered"] == pytest.approx(0.0, abs=1e-12)
    # without a latency the table and the metrics are the earlier ones
    df0 = rc.tracking_table({1: _ramp_run(0.1)}, 5.0)
    assert len(df0) == 2 and "traj_mae_deg_latency_1joints" not in rc.trajectory_metrics(df0)


def test_latency_table_sets_each_count_of_moving_joints_beside_the_thesis():
    runs = {m: _ramp_run(0.05 * m) for m in (1, 2)}
    for r in runs.values():  # four joints, as the excavator's
        r.truth = np.concatenate([r.truth, r.truth], axis=1)
        r.estimate, r.filtered = r.truth.copy(), r.truth.copy()
    t = rc.latency_beside_thesis(rc.tracking_table(runs, 5.0, 1.33))
    assert list(t.moving) == [1, 2]
    assert t.loc[0, "thesis_j4"] == 5.192 and t.loc[1, "thesis_j1"] == 3.020
    assert t.loc[1, "ours_j1"] == pytest.approx(2 * t.loc[0, "ours_j1"])  # twice the speed
    assert t.loc[0, "thesis_mean"] == pytest.approx(np.mean([2.270, 0.836, 2.405, 5.192]))


def test_trajectory_metrics_cover_every_count_of_moving_joints():
    runs = {m: _ramp_run(0.02 * m) for m in (1, 2, 3, 4)}
    m = rc.trajectory_metrics(rc.tracking_table(runs, 5.0, 1.33))
    lat = [m[f"traj_mae_deg_latency_{k}joints"] for k in (1, 2, 3, 4)]
    assert all(b > a for a, b in zip(lat, lat[1:], strict=False))  # faster, later, worse
    assert set(m) >= {f"traj_mae_deg_latency_filtered_{k}joints" for k in (1, 2, 3, 4)}
    assert isinstance(pd.DataFrame([m]), pd.DataFrame)
