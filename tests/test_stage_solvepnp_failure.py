import numpy as np
import pandas as pd
import pytest

from kpwork import docking as dk
from kpwork.stages import solvepnp_failure as st

# true camera positions (x, range) per location, seed 004's order, left negative
TRUTH = {
    "dock": (0.1, 0.5),
    "amcl": (0.15, 1.5),
    "left_close": (-0.1, 0.7),
    "left_far": (-0.35, 1.3),
    "right_close": (0.3, 0.7),
    "right_far": (0.55, 1.3),
}
# estimates with seed 004's pattern: all at x < 0, |x| growing with |x_true| (left_far aside,
# next to amcl), ranges short
SEEDLIKE = {
    "dock": (-0.05, 0.45),
    "amcl": (-0.15, 1.40),
    "left_close": (-0.12, 0.62),
    "left_far": (-0.17, 1.25),
    "right_close": (-0.20, 0.65),
    "right_far": (-0.45, 1.2),
}


def _set(est, truth=TRUTH, flip_share=0.9, n=10, y=0.02):
    """An estimate set: ``n`` P3P and EPnP rows per location at ``est``, and ``n`` ITERATIVE
    rows of which ``flip_share`` are point-reflected."""
    rows = []
    for loc in dk.LOCATIONS:
        (x, r), (xt, rt) = est[loc], truth[loc]
        for m in ("p3p", "epnp"):
            for i in range(n):
                rows.append(
                    dict(
                        location=loc,
                        method=m,
                        failed=False,
                        flipped=False,
                        x_m=x + 1e-3 * i,
                        y_m=y,
                        range_m=r,
                        x_true_m=xt,
                        range_true_m=rt,
                    )
                )
        for i in range(n):
            f = i < round(flip_share * n)
            s = -1 if f else 1
            rows.append(
                dict(
                    location=loc,
                    method="iterative",
                    failed=False,
                    flipped=f,
                    x_m=s * x,
                    y_m=s * y,
                    range_m=s * r,
                    x_true_m=xt,
                    range_true_m=rt,
                )
            )
    return pd.DataFrame(rows)


def test_seedlike_set_reproduces_every_item():
    stats = st.fig2_item_stats(_set(SEEDLIKE))
    assert stats["abs_x_grows"] > 0.9
    assert stats["left_not_mirror"] == pytest.approx(1.0)
    assert stats["x_negative"] == 1.0
    assert stats["range_err_mean_m"] < 0
    assert stats["left_far_nearest_is_amcl"] == 1.0
    assert all(st.fig2_items(stats).values())
    assert set(st.fig2_items(stats)) == set(st.FIG2_ITEMS)


def test_perfect_estimates_reproduce_only_the_growth():
    ok = st.fig2_items(st.fig2_item_stats(_set(TRUTH, flip_share=0.0)))
    assert ok == dict(
        abs_x_grows=True,
        left_not_mirror=False,
        x_negative=False,
        range_under=False,
        left_far_near_amcl=False,
        iterative_flips_most=False,
    )


def test_mirrored_estimates_are_not_asymmetric():
    # estimates mirrored about the truths' axis of each pair (0.1 and 0.1): asymmetry 0
    est = dict(
        SEEDLIKE,
        left_close=(0.1 - 0.3, 0.62),
        right_close=(0.1 + 0.3, 0.65),
        left_far=(0.1 - 0.5, 1.38),
        right_far=(0.1 + 0.5, 1.2),
    )
    stats = st.fig2_item_stats(_set(est))
    assert stats["left_not_mirror"] == pytest.approx(0.0, abs=0.05)
    assert not st.fig2_items(stats)["left_not_mirror"]


def test_shrinking_abs_x_fails_the_growth():
    # |x| falling as |x_true| rises (as tvec's x of a camera facing the board centre does)
    est = {loc: (-0.1 + 0.05 * abs(xt), r - 0.05) for loc, (xt, r) in TRUTH.items()}
    stats = st.fig2_item_stats(_set(est))
    assert stats["abs_x_grows"] < 0
    assert not st.fig2_items(stats)["abs_x_grows"]


def test_one_overestimated_location_fails_the_underestimate():
    est = dict(SEEDLIKE, dock=(-0.05, 0.55))
    stats = st.fig2_item_stats(_set(est))
    assert stats["range_under"] == pytest.approx(5 / 6)
    assert not st.fig2_items(stats)["range_under"]


def test_left_far_away_from_amcl_fails():
    est = dict(SEEDLIKE, left_far=(-0.6, 0.9))
    stats = st.fig2_item_stats(_set(est))
    assert stats["left_far_nearest_is_amcl"] == 0.0
    assert not st.fig2_items(stats)["left_far_near_amcl"]


def test_some_estimates_on_the_positive_side_fail_the_side():
    est = dict(SEEDLIKE, right_close=(0.2, 0.65))
    stats = st.fig2_item_stats(_set(est))
    assert stats["x_negative"] == pytest.approx(5 / 6)
    assert not st.fig2_items(stats)["x_negative"]


@pytest.mark.parametrize(("share", "holds"), [(0.9, True), (0.8, True), (0.5, False)])
def test_flip_share(share, holds):
    stats = st.fig2_item_stats(_set(SEEDLIKE, flip_share=share))
    assert stats["iterative_flips_most"] == pytest.approx(share)
    assert st.fig2_items(stats)["iterative_flips_most"] is holds


def test_failed_solves_and_iterative_are_left_out_of_clusters():
    df = _set(SEEDLIKE, flip_share=1.0)
    bad = df.iloc[:3].assign(failed=True, x_m=np.nan)
    c = st.fig2_clusters(pd.concat([df, bad]))
    assert c.loc["dock", "x_m"] == pytest.approx(SEEDLIKE["dock"][0], abs=0.01)
    assert list(c.index) == list(dk.LOCATIONS)
    with pytest.raises(ValueError, match="dock"):
        st.fig2_clusters(df[df.location != "dock"])


def test_detector_boxes():
    uv = np.array([[100.3, 50.2], [959.0, 719.0], [480.0, 360.0]])
    assert np.array_equal(st.detector_boxes(uv, None, 960, 720), uv)
    per_axis = st.detector_boxes(uv, "resize_per_axis", 960, 720)
    assert np.all(np.abs(per_axis - uv) <= [960 / 1024, 720 / 1024])
    one = st.detector_boxes(uv, "resize_width_factor", 960, 720)
    assert np.allclose(one[:, 0], per_axis[:, 0])
    assert np.allclose(one[:, 1], per_axis[:, 1] * 960 / 720)
    tall = st.detector_boxes(uv, "resize_height_factor", 960, 720)
    assert np.allclose(tall[:, 1], per_axis[:, 1])
    assert np.allclose(tall[:, 0], per_axis[:, 0] * 720 / 960)
    raw = st.detector_boxes(uv, "resize_unmapped", 960, 720)
    assert np.allclose(raw, np.round(uv / [960 / 512, 720 / 512]))
    with pytest.raises(ValueError):
        st.detector_boxes(uv, "bilinear", 960, 720)


def test_base_truth_moves_the_truth_behind_the_camera():
    cam = dk.c920(935.0, 933.0, 482.0, 357.5)
    T_wb = dk.T_world_base(0.0, 0.8, 0.0)
    v = dk.projected_views(dk.Target(), cam, dk.T_base_cam(0.45), [("dock", T_wb)], "box")[0]
    df = pd.DataFrame([dict(view=0, x_true_m=0.1, range_true_m=0.8)])
    out = st.base_truth(df, [v], 0.2)
    assert out.range_true_m.iloc[0] == pytest.approx(1.0)
    assert out.x_true_m.iloc[0] == pytest.approx(0.1)
    # turned by 30 deg, the base lies 0.2 m behind along the heading, sideways too
    T_wb = dk.T_world_base(0.0, 0.8, np.radians(30))
    v = dk.projected_views(dk.Target(), cam, dk.T_base_cam(0.45), [("dock", T_wb)], "box")[0]
    out = st.base_truth(df, [v], 0.2)
    assert out.range_true_m.iloc[0] == pytest.approx(0.8 + 0.2 * np.cos(np.radians(30)))
    assert abs(out.x_true_m.iloc[0] - 0.1) == pytest.approx(0.1)


def test_cause_sets():
    sets = st.fig2_cause_sets()
    assert sets[0] == ()
    # none or one of four resize levels, times the four on/off causes
    assert len(sets) == 5 * 2**4 == len(set(sets))
    assert all(sum(c.startswith("resize") for c in s) <= 1 for s in sets)
    assert st.cause_set_name(()) == "none"


def test_sampled_locations_stay_in_the_allowed_ranges():
    rng = np.random.default_rng(1)
    for _ in range(50):
        lat, rng_, yaw = st.sample_locations(rng, 10.0)
        for loc, x, r in zip(dk.LOCATIONS, lat, rng_, strict=True):
            (x0, x1), (r0, r1) = st.FIG2_ALLOWED[loc]
            assert x0 <= x <= x1 and r0 <= r <= r1
        d = np.hypot(lat, rng_)
        assert d[3] > d[2] and d[5] > d[4]
        assert np.all(np.abs(yaw) <= 10.0)


def test_verdict_prefers_more_items_then_fewer_causes():
    rows = []
    for k in range(4):
        for name, n, ok in [
            ("none", 0, [1, 0, 0, 0, 0, 0]),
            ("a", 1, [1, 1, 1, 0, 0, 0]),
            ("b", 1, [1, 1, 0, 1, 0, 0]),
            ("a + b", 2, [1, 1, 1, 0, 0, k < 3]),
        ]:
            rows.append(
                dict(
                    draw=k,
                    causes=name,
                    n_causes=n,
                    **{f"ok_{i}": bool(v) for i, v in zip(st.FIG2_ITEMS, ok, strict=True)},
                )
            )
    t, best = st.fig2_verdict(pd.DataFrame(rows))
    assert best == "a + b"  # 4 items (the last at a rate of 3/4) against 3
    assert t.set_index("causes").loc["a", "items_reproduced"] == 3
    t, best = st.fig2_verdict(pd.DataFrame(rows), min_rate=0.8)
    assert best == "a"  # a + b's fourth item is below 0.8: a tie at 3, fewer causes wins


def test_sweep_runs_and_keeps_the_first_draws_coordinates():
    from kpwork import params

    S = st.setup(params.load("06_solvepnp_failure", profile="smoke"))
    first = ([0.0, 0.05, -0.2, -0.45, 0.2, 0.45], [0.5, 1.5, 0.7, 1.3, 0.7, 1.3])
    sw = st.fig2_sweep(S, 1, 1, 1.0, 0.0, 0.0, 0.18, 5.0, np.random.default_rng(0), first=first)
    assert len(sw) == 80 and set(sw.causes) == {st.cause_set_name(c) for c in st.fig2_cause_sets()}
    # the base's truth moves only the truth: the same estimates, ranges shorter than truth
    a = sw.set_index("causes")
    assert a.loc["base_truth", "x_negative"] == a.loc["none", "x_negative"]
    assert a.loc["base_truth", "range_err_mean_m"] < a.loc["none", "range_err_mean_m"]


def test_mirrored_model_makes_iterative_land_on_the_point_reflected_pose():
    """With exact corner projections the mirrored model's only exact fit is the
    point-reflected pose (R diag(-1, -1, 1), -t): ITERATIVE's DLT start finds it at every
    location, P3P and EPnP (depths kept positive) never flip; the correct model never flips."""
    from kpwork import params

    S = st.setup(params.load("06_solvepnp_failure", profile="smoke"))
    poses = [
        (loc.name, dk.T_world_base(loc.lateral_m, loc.range_m, loc.yaw_rad)) for loc in S.locations
    ]
    views = dk.projected_views(S.raised, S.camera, S.T_base_cam, poses, "true_box_corners")
    mv = st.mirrored_views(views)
    assert np.allclose(mv[0].P_obj[:, :2], views[0].P_obj[:, :2])
    assert np.allclose(mv[0].P_obj[:, 2], -views[0].P_obj[:, 2]) and mv[0].P_obj[:, 2].max() > 0
    rng = np.random.default_rng(0)
    flip = st.fig2_estimates(S, views, None, 0.0, rng, mirrored=True)
    it = flip[flip.method == "iterative"]
    assert it.flipped.all()
    T = views[0].T_cam_board
    assert np.allclose(it[["x_m", "y_m", "range_m"]].iloc[0], -T[:3, 3], atol=1e-6)
    assert not flip[flip.method != "iterative"].flipped.any()
    plain = st.fig2_estimates(S, views, None, 0.0, rng)
    assert not plain.flipped.any()
    assert np.allclose(plain[["x_m", "y_m", "range_m"]].iloc[0], T[:3, 3], atol=1e-6)


def test_confidence_order_hands_the_boxes_over_permuted():
    from kpwork import params

    S = st.setup(params.load("06_solvepnp_failure", profile="smoke"))
    poses = [
        (loc.name, dk.T_world_base(loc.lateral_m, loc.range_m, loc.yaw_rad)) for loc in S.locations
    ]
    views = dk.projected_views(S.raised, S.camera, S.T_base_cam, poses, "true_box_corners")
    ident = {loc: np.arange(3) for loc in dk.LOCATIONS}
    a = st.fig2_estimates(S, views, None, 0.0, np.random.default_rng(0))
    b = st.fig2_estimates(S, views, None, 0.0, np.random.default_rng(0), order=ident)
    assert np.allclose(a.x_m, b.x_m)
    swap = dict(ident, dock=np.array([1, 0, 2]))
    c = st.fig2_estimates(S, views, None, 0.0, np.random.default_rng(0), order=swap)
    moved = (c.x_m - a.x_m).abs().to_numpy() + (c.range_m - a.range_m).abs().to_numpy()
    assert np.all(moved[c.location == "dock"] > 1e-3) and np.allclose(
        moved[c.location != "dock"], 0
    )


# ---------------------------------------------------------------- the notebook's sections
@pytest.fixture(scope="module")
def smoke():
    from kpwork import params

    P = params.load("06_solvepnp_failure", profile="smoke")
    S = st.setup(P)
    rng = np.random.default_rng(P.seed)
    shots = dk.render_shots(
        S.raised,
        S.camera,
        S.T_base_cam,
        S.locations,
        P.images_per_location,
        P.jitter_m,
        P.jitter_deg,
        rng,
    )
    return P, S, shots


def test_reading_tvec_as_the_position_is_the_lateral_error_and_minus_rt_t_is_none(smoke):
    P, S, shots = smoke
    assert (st.box_check(S, shots).max_box_diff_px < 3.0).all()  # the boxes hold the corners
    exact = dk.views_from_shots(shots, "true_box_corners", S.camera, S.raised)
    read_tvec, t_read = st.exact_readings(S, exact, np.random.default_rng(0))
    med = t_read.groupby("case").lateral_rmse_cm.median()
    assert med["-R^T t"] < 0.1 and med["tvec as position"] > 5.0
    text, by_loc = st.reading_verdict(read_tvec, t_read)
    assert f"{med['tvec as position']:.1f} cm lateral RMSE" in text
    assert list(by_loc.location) == list(dk.LOCATIONS)


def test_remedies_read_every_case_once_per_method(smoke):
    P, S, shots = smoke
    box = dk.views_from_shots(shots, "box", S.camera, S.raised)
    corners = dk.views_from_shots(shots, "corners", S.camera, S.raised)
    rem = st.remedies(S, P, shots, box, corners, np.random.default_rng(0))
    assert len(rem) == 8 and rem.case.is_unique
    fixed = rem[rem.case == st.REMEDY_CORNERS].iloc[0]
    seed = rem[rem.case == "seed 004: EPnP, boxes, tvec"].iloc[0]
    assert fixed.lateral_rmse_cm < seed.lateral_rmse_cm and fixed.flip_rate == 0


def _raise_frame():
    rows = [
        dict(method="iterative", iterative_init="homography", flip_rate=0.05),
        dict(method="iterative", iterative_init="dlt", flip_rate=0.4),
        dict(method="iterative", iterative_init="dlt", flip_rate=0.9),
        dict(method="epnp", iterative_init="", flip_rate=0.01),
        dict(method="recommended", iterative_init="", flip_rate=0.0),
    ]
    return pd.DataFrame(rows)


def test_the_raise_verdict_and_the_summary_table():
    rv = st.raise_verdict(_raise_frame())
    assert rv.flat == 0.05 and list(rv.dlt) == [0.4, 0.9] and rv.others == 0.01
    assert "flips at most 5%" in rv.text and "flips 40%-90% of poses" in rv.text
    t_read = pd.DataFrame({"case": ["tvec as position", "-R^T t"], "lateral_rmse_cm": [30.0, 0.0]})
    t_box = pd.DataFrame(
        {"case": ["box corners (masks)", "true 12 corners"], "lateral_rmse_cm": [3.0, 0.1]}
    )
    worst = pd.Series({"lateral_rmse_cm": 2.0, "lateral_crlb_cm": 1.9})
    v = st.verdict_table(t_read, t_box, rv, worst)
    assert list(v.measured_cm.fillna(-1)) == [30.0, 3.0, -1, 2.0]
    assert list(v.remaining_when_fixed_cm.fillna(-1)) == [0.0, 0.1, -1, 1.9]
    assert v.flip_rate.iloc[2] == 0.9 and v.flip_rate_when_fixed.iloc[2] == 0.01


def test_the_conditioning_verdict_reads_the_worst_case_at_the_papers_size():
    rows = [
        dict(
            scale=s,
            distance_m=d,
            noise_px=n,
            lateral_rmse_cm=s * d * n,
            lateral_crlb_cm=0.9 * d * n / s,
            lateral_rmse_over_crlb=1.1,
        )
        for s in (1.0, 2.0)
        for d in (0.5, 2.0)
        for n in (0.5, 2.0)
    ]
    t = pd.DataFrame(rows)
    text, worst = st.conditioning_verdict(t)
    assert (worst.scale, worst.distance_m, worst.noise_px) == (1.0, 2.0, 2.0)
    assert "grows from 0.23 cm (0.5 m, 0.5 px) to 3.6 cm (2 m, 2 px)" in text
    assert "A target x1 there" in text  # the smallest scale at the worst case
    assert len(st.conditioning_figure(t).axes) == 2


def test_fig2_sentence_and_metrics_name_the_best_set_and_what_it_misses():
    items = list(st.FIG2_ITEMS)
    rates = pd.DataFrame(
        [
            {
                "causes": "none",
                "items_reproduced": 1,
                **{i: float(k == 0) for k, i in enumerate(items)},
            },
            {
                "causes": "base_truth",
                "items_reproduced": 4,
                **{i: (0.9 if k < 4 else 0.2) for k, i in enumerate(items)},
            },
        ]
    )
    text = st.fig2_sentence(rates, "base_truth", 0.5)
    assert "alone reproduces 1 of 6 items" in text and "'base_truth': 4 of 6" in text
    assert f"Unexplained: {items[4]} (best 20% of draws, by 'none')" not in text
    assert f"{items[4]} (best 20% of draws, by 'base_truth')" in text
    mc = pd.DataFrame(
        {
            "method": ["recommended", "iterative"],
            "flipped": [False, True],
            "failed": [False, False],
            "trial": [0, 0],
            "points": ["box", "box"],
        }
    )
    eff = pd.DataFrame({"method": ["recommended"], "lateral_rmse_over_crlb": [1.05]})
    at_range = pd.DataFrame({"lateral_rmse_cm": [0.1, 0.5]})
    rem = pd.DataFrame({"case": [st.REMEDY_CORNERS], "lateral_rmse_cm": [0.4], "flip_rate": [0.0]})
    t_read = pd.DataFrame({"case": ["tvec as position", "-R^T t"], "lateral_rmse_cm": [30.0, 0.0]})
    t_box = pd.DataFrame({"case": ["box corners (masks)"], "lateral_rmse_cm": [3.0]})
    m = st.stage_metrics(
        {"repro_x": 1.0},
        t_read,
        t_box,
        st.raise_verdict(_raise_frame()),
        mc,
        eff,
        at_range,
        rem,
        rates,
        "base_truth",
        0.5,
    )
    assert m["repro_x"] == 1.0 and m["iterative_flip_rate_mc"] == 1.0
    assert m["recommended_lateral_rmse_cm_1px_1p5m"] == 0.5
    assert m["fig2_items_reproduced"] == 4 and m["fig2_items_reproduced_no_cause"] == 1
    assert m[f"fig2_item_{items[0]}"] == 1.0 and m[f"fig2_item_{items[5]}"] == 0.0
    names = [st.cause_set_name(c) for c in st.fig2_cause_sets()]
    assert m["fig2_best_causes_index"] == names.index("base_truth")
