"""kpwork.stages.train_keypoints: notebook 04's jobs, evaluation, panels, tables and metrics."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from kpwork import datasets as ds
from kpwork import detector as dt
from kpwork import params
from kpwork.stages import train_keypoints as tk

STEM = "04_train_keypoints"


def _params(**changes) -> params.Params:
    values = dict(params.load(STEM, profile="smoke")._values)
    values.update(changes)
    return params.Params(STEM, values, "test")


def test_jobs_one_per_robot_condition_and_seed_with_the_verdict_conditions_shortened(tmp_path):
    P = _params(model_dir=str(tmp_path / "models"), inpainted_root=str(tmp_path / "inp"))
    conds = tk.conditions(P)
    assert conds == {
        "panda": ["markers", "telea", "learned", "paired_exemplar", "clean"],
        "excavator": ["learned"],
    }
    assert P.headline_seeds == 2 and tk.headline(P) == ["learned", "clean", "paired_exemplar"]
    data = {r: tmp_path / "syn" / r for r in conds}
    jobs = tk.jobs(P, conds, data)
    seeds = {"learned": 2, "paired_exemplar": 2, "clean": 2}
    assert [j.run_key for j in jobs] == [
        ("panda", c, k) for c in conds["panda"] for k in range(seeds.get(c, 1))
    ] + [("excavator", "learned", 0)]
    by = {j.run_key: j for j in jobs}
    assert Path(by["panda", "markers", 0].images) == data["panda"] / "train" / "markers"
    assert Path(by["panda", "markers", 0].val_images) == data["panda"] / "val" / "markers"
    assert (
        Path(by["panda", "learned", 1].val_images)
        == tmp_path / "inp" / "panda" / "learned" / "val" / "images"
    )
    assert (
        Path(by["panda", "paired_exemplar", 0].images)
        == tmp_path / "inp" / "panda" / "paired_exemplar" / "train" / "images"
    )
    # seed index 0 keeps the path notebooks 05 and 07 read
    assert (
        Path(by["excavator", "learned", 0].checkpoint)
        == tmp_path / "models" / "detector_excavator_learned.pt"
    )
    assert Path(by["panda", "clean", 0].checkpoint).name == "detector_panda_clean.pt"
    assert Path(by["panda", "clean", 1].checkpoint).name == "detector_panda_clean_seed1.pt"
    assert [by["panda", "clean", k].tcfg.seed for k in (0, 1)] == [P.seed, P.seed + 1]
    # the headline conditions alike but the seed; the Panda trains no context stage
    # (refine_robots: excavator), the excavator every stage; the verdict ones half the steps
    heads = [by["panda", c, 1].tcfg for c in ("learned", "clean", "paired_exemplar")]
    assert heads[0] == heads[1] == heads[2]
    full, short = by["panda", "clean", 0].tcfg, by["panda", "markers", 0].tcfg
    assert (full.coarse_steps, full.refine_steps, full.wide_steps) == (4, 0, 0)
    assert (short.coarse_steps, short.refine_steps, short.wide_steps) == (2, 0, 0)  # half
    exc = by["excavator", "learned", 0].tcfg
    assert (exc.coarse_steps, exc.refine_steps, exc.wide_steps) == (4, 4, 3)
    assert by["panda", "clean", 0].cfg_kw == tk.net_kwargs(P) and by["panda", "clean", 0].fill_masks
    assert by["panda", "clean", 0].cfg_kw["hole_rho_px"] == (8.0, 2.0)
    assert tk.net_kwargs(_params(refine_mode="plain"))["wide_crop_px"] == 0


def test_the_params_refuse_an_unfair_headline_and_passes_that_read_untrained_stages():
    with pytest.raises(ValueError, match=r"\['clean'\] are also verdict_conditions"):
        tk.headline(_params(verdict_conditions=("markers", "clean")))
    with pytest.raises(ValueError, match="leaves \\['panda'\\] without them"):
        tk.refine_robots(_params(passes="no_wide"))
    assert tk.refine_robots(_params(passes="no_wide", refine_robots=("panda", "excavator"))) == [
        "panda",
        "excavator",
    ]
    assert tk.refine_robots(_params(refine_robots=())) == []
    with pytest.raises(ValueError, match="unknown robots"):
        tk.refine_robots(_params(refine_robots=("baxter",)))
    assert tk.n_seeds(_params(), "excavator", "learned") == 1
    assert tk.n_seeds(_params(), "panda", "markers") == 1


def _fake_dataset(path: Path, splits):
    path.mkdir(parents=True)
    (path / "manifest.json").write_text(json.dumps({"images": {s: [] for s in splits}}))
    for s in splits:
        for kind in ("markers", "clean"):
            (path / s / kind).mkdir(parents=True)


def test_missing_conditions_and_splits_fail_clearly_unless_the_params_skip_them(tmp_path):
    data = {"panda": tmp_path / "syn" / "panda", "excavator": tmp_path / "syn" / "excavator"}
    _fake_dataset(data["panda"], ["train", "val", "test", "test_plain"])
    _fake_dataset(data["excavator"], ["train", "val", "test"])
    inp = tmp_path / "inp" / "panda" / "learned"
    for s in ("train", "val"):
        (inp / s / "images").mkdir(parents=True)
    (inp / "manifest.json").write_text(json.dumps({"files": {}}))
    conds = {"panda": ["markers", "learned", "paired_exemplar"], "excavator": ["clean"]}
    skip = _params(inpainted_root=str(tmp_path / "inp"), missing_data="skip")
    got, notes = tk.available(skip, conds, data)
    assert got == {"panda": ["markers", "learned"], "excavator": ["clean"]}
    assert len(notes) == 1 and "panda/paired_exemplar" in notes[0] and "03_inpainting" in notes[0]
    fail = _params(inpainted_root=str(tmp_path / "inp"), missing_data="fail")
    with pytest.raises(ds.DatasetError, match="paired_exemplar.*03_inpainting"):
        tk.available(fail, conds, data)
    assert tk.eval_splits(skip, {"panda": data["panda"]}) == (["test", "test_plain"], [])
    splits, notes = tk.eval_splits(skip, data)
    assert splits == ["test"] and "excavator" in notes[0]
    with pytest.raises(ds.DatasetError, match="no test_plain split"):
        tk.eval_splits(fail, data)


def _result(cond, k, **kw):
    return {
        "robot": "panda",
        "condition": cond,
        "seed_index": k,
        "seed": k,
        "n_images": 6,
        "steps_planned": 8,
        "steps_done": 8,
        "schedule": "one-cycle over steps",
        "labelled_clean_reads": 0,
        **kw,
    }


def test_check_alike_passes_the_same_recipe_and_names_any_difference(tmp_path):
    P = _params(model_dir=str(tmp_path / "m"), inpainted_root=str(tmp_path / "inp"))
    conds = {"panda": ["markers", "learned", "clean"], "excavator": []}
    jobs = tk.jobs(P, conds, {"panda": tmp_path / "p", "excavator": tmp_path / "e"})
    heads = ["learned", "clean"]
    res = [_result(j.condition, j.seed_index) for j in jobs]
    tk.check_alike(jobs, res, heads)  # markers trains half the steps: not a headline condition
    bad = [dict(r) for r in res]
    bad[-1]["n_images"] = 5
    with pytest.raises(ValueError, match="seed 1: learned and clean.*n_images"):
        tk.check_alike(jobs, bad, heads)
    other = list(jobs)
    other[-1] = replace(jobs[-1], tcfg=replace(jobs[-1].tcfg, coarse_steps=9))
    with pytest.raises(ValueError, match="coarse_steps"):
        tk.check_alike(other, res, heads)
    assert tk.learned_protocol(res) == "unpaired"
    res[1]["labelled_clean_reads"] = 3
    assert tk.learned_protocol(res) == "paired"
    assert tk.learned_protocol(res[:1]) == "not trained"
    assert tk.condition_label("paired_exemplar") == "paired_exemplar (upper bound, no real rig)"


def test_seed_summary_and_the_spread_verdict():
    rows = [
        ("panda", "learned", 0, 1.0),
        ("panda", "learned", 1, 1.2),
        ("panda", "clean", 0, 0.9),
        ("panda", "clean", 1, 1.0),
        ("panda", "markers", 0, 20.0),
    ]
    table = pd.DataFrame(
        [
            {"robot": r, "condition": c, "seed": k, "err_mean_px": e, "within5": 1.0, "oks_ap": 1.0}
            for r, c, k, e in rows
        ]
    ).set_index(["robot", "condition", "seed"])
    s = tk.seed_summary(table)
    assert s.loc[("panda", "learned")].err_mean_px == pytest.approx(1.1)
    assert s.loc[("panda", "learned")].err_mean_px_std == pytest.approx(np.std([1.0, 1.2], ddof=1))
    assert s.loc[("panda", "learned")].n_seeds == 2
    assert s.loc[("panda", "learned")].err_mean_px_seeds == "1.000, 1.200"
    assert np.isnan(s.loc[("panda", "markers")].err_mean_px_std)
    assert tk.spread_verdict(1.1, 0.14, 0.95, 0.07) == "inside the spread"
    assert tk.spread_verdict(1.5, 0.1, 0.95, 0.07) == "outside the spread"
    assert tk.spread_verdict(1.5, np.nan, 0.95, np.nan) == "spread not measured (one seed)"
    head = tk.headline_table({"test": s}, ["learned", "clean"])
    assert head.loc["learned", "vs_clean"] == "inside the spread"
    assert head.loc["learned", "minus_clean_px"] == pytest.approx(0.15)
    assert head.index[1].startswith("clean (oracle")
    (line,) = tk.headline_sentences({"test": s}, ["learned", "clean"])
    assert line == (
        f"test: learned 1.100 ± {np.std([1.0, 1.2], ddof=1):.3f} px (2 seeds) against clean "
        f"0.950 ± {np.std([0.9, 1.0], ddof=1):.3f} px: inside the spread"
    )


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


def test_stage_metrics_name_each_condition_robot_split_and_seed():
    def table(shift):
        return pd.DataFrame(
            [
                {"robot": "panda", "condition": "learned", "seed": 0, "err_mean_px": 0.6 + shift},
                {"robot": "panda", "condition": "learned", "seed": 1, "err_mean_px": 0.8 + shift},
                {"robot": "panda", "condition": "clean", "seed": 0, "err_mean_px": 0.5 + shift},
                {"robot": "panda", "condition": "clean", "seed": 1, "err_mean_px": 0.5 + shift},
                {"robot": "excavator", "condition": "learned", "seed": 0, "err_mean_px": 0.7},
            ]
        ).set_index(["robot", "condition", "seed"])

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
            self.timing = {"train_s": s}
            self.meta = {"steps_planned": 8, "steps_done": 8, "n_train": 6}

    models = {
        ("panda", "learned", 0): Det(10.0),
        ("panda", "learned", 1): Det(12.0),
        ("panda", "clean", 0): Det(11.0),
        ("panda", "clean", 1): Det(11.0),
        ("excavator", "learned", 0): Det(30.0),
    }
    results = [
        _result(c, k, robot=r, labelled_clean_reads=4 if c == "clean" else 0) for r, c, k in models
    ]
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
        {"test": table(0.0), "test_plain": table(-0.1)},
        models,
        gaps,
        55.0,
        12.0,
        abl,
        {"err_mean_px": 0.8},
        {"err_mean_px": 0.9},
        results,
        ["learned", "clean"],
    )
    assert m["learned_protocol"] == "unpaired"
    assert m["err_mean_px_learned"] == pytest.approx(0.7)  # the mean over seeds
    assert m["err_mean_px_learned_std"] == pytest.approx(np.std([0.6, 0.8], ddof=1))
    assert (m["err_mean_px_learned_seed0"], m["err_mean_px_learned_seed1"]) == (0.6, 0.8)
    assert m["err_mean_px_learned_plain"] == pytest.approx(0.6)
    assert m["err_mean_px_learned_plain_seed1"] == pytest.approx(0.7)
    assert m["err_mean_px_learned_excavator"] == 0.7
    assert "err_mean_px_learned_excavator_std" not in m  # not a headline: one seed
    assert m["learned_over_clean_err_ratio"] == pytest.approx(1.4)
    assert m["learned_over_clean_err_ratio_plain"] == pytest.approx(0.6 / 0.4)
    assert m["learned_vs_clean_spread"] == "outside the spread"
    assert m["train_s_learned"] == 11.0 and m["n_seeds_learned"] == 2
    assert m["train_s_learned_excavator"] == 30.0 and m["train_s_per_condition"] == 30.0
    assert m["train_s_headline_mean"] == pytest.approx(11.0) and m["n_trainings"] == 5
    assert m["labelled_clean_reads_learned"] == 0 and m["labelled_clean_reads_clean"] == 8
    assert m["steps_done_learned"] == m["steps_planned_learned"] == 8
    assert m["train_err_clean_px_learned_excavator"] == 0.9
    assert m["passes_ms_learned_coarse_refine"] == 20.0
    assert m["eval20_err_mean_px"] == 0.8 and m["trajectory_err_mean_px"] == 0.9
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
    seeded = tk.steps_table({("panda", "a", 0): hist["panda", "a"], ("panda", "a", 2): []})
    assert list(seeded.columns) == ["panda/a"]
    assert tk.first_seed({("panda", "a", 0): 1, ("panda", "a", 1): 2}) == {("panda", "a"): 1}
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
