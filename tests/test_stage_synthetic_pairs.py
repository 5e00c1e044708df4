"""kpwork.stages.synthetic_pairs: notebook 02's setup, panels, tables and metrics."""

import numpy as np
import pytest

from kpwork import datasets as ds
from kpwork import params
from kpwork.robots import load_spec
from kpwork.stages import synthetic_pairs as st

STEM = "02_synthetic_pairs"


def _marker(err, detected=True, eligible=True, refined=True, name="m0", err_1x=None):
    return {
        "name": name,
        "detected": detected,
        "eligible": eligible,
        "refined": refined,
        "err_px": err,
        "err_1x_px": err if err_1x is None else err_1x,
        "corner_mean_offset_px": 0.1,
        "side_px": 30.0,
        "normal_deg": 20.0,
        "visible_frac": 1.0,
        "uv_true": [10.0, 20.0],
    }


@pytest.fixture(scope="module")
def small(tmp_path_factory, cams):
    out = tmp_path_factory.mktemp("sp") / "panda"
    cfg = ds.GenConfig(robot="panda", splits={"train": 2, "test": 1}, seed=4)
    return ds.generate(load_spec("panda"), cfg, *cams, out, workers=1, progress=False)


def test_a_robots_generation_config_comes_from_its_own_keys():
    P = params.load(STEM, profile="smoke")
    cfg = st.config_from_params(P, "excavator")
    assert cfg.robot == "excavator"
    labelled = ("train", "val", "test", "eval", "trajectory")
    want = {s: getattr(P, f"excavator_n_{s}") for s in labelled}
    want["unpaired"] = P.excavator_n_unpaired
    assert cfg.splits == want
    assert (cfg.clutter, cfg.blur_sigma_px, cfg.mask_grow_px) == (
        P.clutter,
        P.blur_sigma_px,
        P.mask_grow_px,
    )
    assert cfg.made_splits()["test_plain"] == (P.excavator_n_test if P.clutter else 0)
    # no unpaired images asked: no unpaired split (and the dataset's identity as before it)
    P0 = params.Params(STEM, {**P._values, "excavator_n_unpaired": 0}, "test")
    assert "unpaired" not in st.config_from_params(P0, "excavator").splits
    assert cfg.background_rgb == P.background_rgb and all(type(v) is int for v in P.background_rgb)
    assert (cfg.mask_scale, cfg.bb_size_px, cfg.seed) == (P.mask_scale, P.bb_size_px, P.seed)
    assert st.config_from_params(P, "panda").splits["train"] == P.panda_n_train


def test_generation_metrics_pool_robots_and_count_only_eligible_markers_for_the_rate():
    mans = {
        "a": {
            "images": {
                "train": [{"id": 0, "markers": [_marker(0.1), _marker(0.3)]}],
                "test": [{"id": 0, "markers": [_marker(None, detected=False)]}],
            }
        },
        "b": {
            "images": {
                "train": [
                    {
                        "id": 0,
                        "markers": [_marker(0.2), _marker(None, detected=False, eligible=False)],
                    }
                ]
            }
        },
    }
    timings = {
        "a": {"pairs": 10, "wall_s": 2.0, "render_s_sum": 2.0, "workers": 2},
        "b": {"pairs": 30, "wall_s": 2.0, "render_s_sum": 3.0, "workers": 1},
        "c": {},
    }  # a reused dataset: no timing
    m = st.generation_metrics(timings, mans)
    assert m["label_err_mean_px"] == pytest.approx(0.2)  # detected markers of both robots
    assert m["label_err_mean_px_a"] == pytest.approx(0.2)
    assert m["label_err_max_px_b"] == pytest.approx(0.2)
    assert m["marker_detect_rate_a"] == pytest.approx(2 / 3)  # every marker is eligible
    assert m["marker_detect_rate_b"] == 1.0 and m["marker_detect_rate_all_b"] == 0.5
    assert m["marker_detect_rate"] == pytest.approx(3 / 4)
    assert m["pairs_per_s"] == pytest.approx(40 / 4.0)
    assert m["pairs_per_s_b"] == pytest.approx(15.0)
    assert m["render_only_per_s_a"] == pytest.approx(10 / 1.0)
    assert "pairs_per_s_c" not in m
    assert (m["n_pairs_a_train"], m["n_pairs_a_test"], m["n_pairs_b_train"]) == (1, 1, 1)
    assert m["n_unpaired_a"] == 0 and m["clutter"] == 0 and "unpaired_min_config_dist_rad" not in m
    mans["a"]["images"]["unpaired"] = [{"id": 0, "split": "unpaired", "files": {}}]
    mans["a"]["unpaired_min_config_dist_rad"] = 0.07
    mans["a"]["identity"] = {"config": {"clutter": True}}
    m = st.generation_metrics(timings, mans)  # the unpaired entries (no markers) are skipped
    assert m["n_unpaired_a"] == 1 and m["unpaired_min_config_dist_rad"] == 0.07
    assert m["clutter"] == 1 and m["label_err_mean_px_a"] == pytest.approx(0.2)


def test_the_marker_table_and_summary_agree(small):
    man = ds.load_manifest(small.path)
    df = ds.marker_tables({"panda": man})
    tab = st.summary_table(df)
    n_markers = len(load_spec("panda").markers)
    assert len(tab) == n_markers and (tab.markers == 3).all()
    det = df[df.detected]
    assert tab.err_mean_px.mean() == pytest.approx(
        det.groupby("marker").err_px.mean().mean(), abs=1e-3
    )
    places = st.marker_placements({"panda": load_spec("panda")})
    assert sorted(places.marker) == sorted(tab.index.get_level_values("marker"))


def test_pair_panels_draw_labels_and_the_mask_on_copies(small):
    man = ds.load_manifest(small.path)
    imgs, titles = st.pair_panels(small.path, man, "panda", 3)  # 1 train, 2 test asked: 1 there
    assert len(imgs) == 6 and titles[0] == "panda train 0: labels" and titles[4] == "mask"
    rec = man["images"]["train"][0]
    marked = ds.read_rgb(small.path / "train" / "markers" / "000000.png")
    mask = ds.read_mask(small.path / "train" / "mask" / "000000.png") > 0
    lab, over, clean = imgs[:3]
    np.testing.assert_array_equal(over[~mask], marked[~mask])  # the overlay is the mask only
    assert (over[mask] != marked[mask]).any()
    np.testing.assert_array_equal(clean, ds.read_rgb(small.path / "train" / "clean" / "000000.png"))
    m = next(m for m in rec["markers"] if m["detected"])
    u, v = (int(round(c)) for c in m["uv"])
    # the green label dot (radius 2), off the blue cross drawn over its centre at the truth
    assert lab[v + 1, u + 1, 1] > 200 and lab[v + 1, u + 1, 0] < 100
    assert (lab[v, u] != marked[v, u]).any()


def test_integrity_names_a_changed_file(small, tmp_path):
    import shutil

    st.check_integrity({"panda": small})
    copy = tmp_path / "panda"
    shutil.copytree(small.path, copy)
    f = copy / "train" / "clean" / "000001.png"
    f.write_bytes((copy / "train" / "clean" / "000000.png").read_bytes())

    class G:
        path = copy

    with pytest.raises(ds.DatasetError, match="train/clean/000001.png"):
        st.check_integrity({"panda": G})


def test_figures_have_their_panels(small):
    man = ds.load_manifest(small.path)
    df = ds.marker_tables({"panda": man})
    assert len(st.label_error_figure(df).axes) >= 3
    assert len(st.detection_figure(df, 15.0, 60.0).axes) >= 1
    assert len(st.coverage_figure({"panda": man}, 320, 240).axes) >= 1
