"""kpwork.stages.train_keypoints: notebook 04's jobs, evaluation, panels, tables and metrics."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from kpwork import detector as dt
from kpwork import params
from kpwork.stages import train_keypoints as tk

STEM = "04_train_keypoints"


def _params(**changes) -> params.Params:
    values = dict(params.load(STEM, profile="smoke")._values)
    values.update(changes)
    return params.Params(STEM, values, "test")


def test_jobs_one_per_robot_and_condition_with_the_verdict_conditions_shortened(tmp_path):
    P = _params(model_dir=str(tmp_path / "models"), inpainted_root=str(tmp_path / "inp"))
    conds = tk.conditions(P)
    assert conds == {"panda": ["markers", "telea", "learned", "clean"], "excavator": ["learned"]}
    data = {r: tmp_path / "syn" / r for r in conds}
    jobs = tk.jobs(P, conds, data)
    assert [j.key for j in jobs] == [("panda", c) for c in conds["panda"]] + [
        ("excavator", "learned")
    ]
    by = {j.key: j for j in jobs}
    assert Path(by["panda", "markers"].images) == data["panda"] / "train" / "markers"
    assert (
        Path(by["panda", "telea"].images)
        == tmp_path / "inp" / "panda" / "telea" / "train" / "images"
    )
    assert (
        Path(by["excavator", "learned"].checkpoint)
        == tmp_path / "models" / "detector_excavator_learned.pt"
    )
    full, short = by["panda", "clean"].tcfg, by["panda", "markers"].tcfg
    assert (full.coarse_steps, full.refine_steps, full.wide_steps) == (4, 4, 3)
    assert (short.coarse_steps, short.refine_steps, short.wide_steps) == (2, 2, 2)  # half
    assert by["panda", "clean"].cfg_kw == tk.net_kwargs(P) and by["panda", "clean"].fill_masks
    assert by["panda", "clean"].cfg_kw["hole_rho_px"] == (8.0, 2.0)
    assert tk.net_kwargs(_params(refine_mode="plain"))["wide_crop_px"] == 0


def test_evaluation_of_exact_predictions_is_perfect_and_of_shifted_ones_is_their_shift():
    rng = np.random.default_rng(0)
    uv = rng.uniform(50, 250, (6, 4, 2))
    vis = np.ones((6, 4), bool)
    vis[0, 1] = False
    wh = np.full((6, 2), 200.0)
    coco = {
        "images": [{"id": i, "width": 320, "height": 240} for i in range(6)],
        "annotations": [
            {
                "id": i + 1,
                "image_id": i,
                "category_id": 1,
                "iscrowd": 0,
                "area": 200.0 * 200.0,
                "bbox": [40, 40, 200, 200],
                "num_keypoints": 4,
                "keypoints": [
                    c for k in range(4) for c in ([*uv[i, k], 2] if vis[i, k] else [0, 0, 0])
                ],
            }
            for i in range(6)
        ],
        "categories": [{"id": 1, "name": "robot", "keypoints": list("abcd"), "skeleton": []}],
    }
    pred = np.concatenate([uv, np.ones((6, 4, 1))], axis=-1)
    m = tk.evaluate(pred, uv, vis, wh, coco, list(range(6)), [0.025] * 4)
    assert m["err_mean_px"] == 0 and m["pck02"] == 1 and m["oks_ap"] == pytest.approx(1.0)
    assert m["bias_px"] == 0 and m["n_keypoints"] == 23
    shifted = pred + np.array([3.0, 4.0, 0.0])
    m = tk.evaluate(shifted, uv, vis, wh, coco, list(range(6)), [0.025] * 4)
    assert m["err_mean_px"] == pytest.approx(5.0) and m["bias_px"] == pytest.approx(5.0)
    assert m["within5"] == 0 and m["within10"] == 1


def test_failure_panels_show_each_conditions_worst_images():
    imgs = np.zeros((4, 60, 80, 3), np.uint8)
    uv = np.full((4, 2, 2), 30.0)
    vis = np.ones((4, 2), bool)
    pred = np.concatenate([uv, np.ones((4, 2, 1))], axis=-1)
    bad = pred.copy()
    bad[2, 0, :2] += 9.0  # image 2 the worst, then image 0
    bad[0, 1, :2] += 1.0
    truth = (imgs, uv, vis, None, [10, 11, 12, 13], None)
    out, titles = tk.failure_panels({("panda", "a"): bad, ("panda", "b"): pred}, truth, ["a"])
    assert titles == ["a: image 12, worst 12.7 px", "a: image 10, worst 1.4 px"]
    assert len(out) == 2 and out[0].any()  # drawn on copies
    assert not imgs.any()


def test_stage_metrics_name_each_condition_and_robot():
    table = pd.DataFrame(
        [
            {"robot": "panda", "condition": "learned", "err_mean_px": 0.6},
            {"robot": "panda", "condition": "clean", "err_mean_px": 0.5},
            {"robot": "excavator", "condition": "learned", "err_mean_px": 0.7},
        ]
    ).set_index(["robot", "condition"])
    gaps = pd.DataFrame(
        [
            {
                "robot": "excavator",
                "condition": "learned",
                "train_err_own_images_px": 0.4,
                "train_err_clean_renders_px": 0.9,
            }
        ]
    ).set_index(["robot", "condition"])

    class Det:
        def __init__(self, s):
            self.timing, self.meta = {"train_s": s}, {"steps_planned": 8, "steps_done": 8}

    models = {("panda", "learned"): Det(10.0), ("excavator", "learned"): Det(30.0)}
    abl = [
        {
            "condition": "learned",
            "schedule": "coarse + refine",
            "err_mean_px": 1.0,
            "err_median_px": 0.9,
            "ms_per_frame": 20.0,
        }
    ]
    m = tk.stage_metrics(
        table, models, gaps, 55.0, 12.0, abl, {"err_mean_px": 0.8}, {"err_mean_px": 0.9}
    )
    assert m["err_mean_px_learned"] == 0.6 and m["err_mean_px_learned_excavator"] == 0.7
    assert m["train_s_learned_excavator"] == 30.0 and m["train_s_per_condition"] == 30.0
    assert m["train_err_clean_px_learned_excavator"] == 0.9
    assert m["passes_ms_learned_coarse_refine"] == 20.0
    assert m["eval20_err_mean_px"] == 0.8 and m["trajectory_err_mean_px"] == 0.9
    assert m["learned_over_clean_err_ratio"] == pytest.approx(1.2)
    assert (m["train_wall_s"], m["infer_ms_per_frame"]) == (55.0, 12.0)


def test_small_helpers():
    assert tk.best_condition({("panda", "learned"): 1}, ["markers", "learned"]) == "learned"
    assert tk.best_condition({}, ["markers", "clean"]) == "clean"

    class Det:
        def frame_ms(self, imgs, n):
            return np.array([100.0, 3.0, 5.0, 4.0])[:n]

    assert tk.infer_ms(Det(), None, 4)[0] == 4.0  # the first (warm-up) frame left out
    assert tk.infer_ms(Det(), None, 1)[0] == 100.0
    hist = {
        ("panda", "a"): [
            {"stage": "coarse", "step": 9, "val_err_px": 2.0},
            {"stage": "coarse", "step": 19, "val_err_px": 1.5},
            {"stage": "refine", "step": 9, "val_err_px": 9.0},
        ]
    }
    steps = tk.steps_table(hist)
    assert list(steps.index) == [10, 20] and list(steps["panda/a"]) == [2.0, 1.5]
    err = np.array([[1.0, np.nan], [3.0, 2.0]])
    uv = np.zeros((2, 2, 2))
    pred = np.concatenate([uv + [[[1.0, 0.0]], [[3.0, 0.0]]], np.ones((2, 2, 1))], axis=-1)
    vis = np.isfinite(err)
    tab = tk.keypoint_tables({("panda", "a"): pred}, (None, uv, vis), ["k0", "k1"], "panda", ["a"])
    assert list(tab.loc["a"].mean_px) == [2.0, 3.0]


def test_a_verdict_condition_trains_its_share_of_every_stage():
    tcfg = dt.TrainConfig(coarse_steps=100, refine_steps=10, wide_steps=0, val_every=10)
    assert tk.condition_train_config(tcfg, False, 0.2) is tcfg
    short = tk.condition_train_config(tcfg, True, 0.2)
    assert (short.coarse_steps, short.refine_steps, short.wide_steps) == (20, 2, 0)
    with pytest.raises(ValueError, match="verdict_step_frac"):
        tk.condition_train_config(tcfg, True, 0.0)
