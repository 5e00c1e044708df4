# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 09 · Self-supervised keypoint discovery (SparKey, seed 003)
#
# Seed 003 (SparKey) finds keypoints on objects without a label. Copy-paste images of single
# objects, written as COCO annotations, train an instance segmenter (Mask R-CNN: bbox AP 0.844,
# segm AP 0.846 on synthetic validation, Tables 2-3). Each segmented object goes to a
# KeypointNet-style network that predicts 10 keypoints with depth, trained on pairs of views of
# known relative pose by multi-view consistency, Procrustes relative pose, separation,
# silhouette and variance losses, plus SparKey's own depth loss (Table 4: essential) with
# Table 8's weights.
#
# Here the objects are pybullet_data meshes rendered from cameras on a sphere around them
# (exact poses, depth and masks), the segmenter is a compact bottom-up one in plain torch and
# the discovered keypoints are scored by the relative rotation they recover on held-out pairs
# against the true one, beside a classical ORB + depth + RANSAC baseline on the same pairs.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/09_keypoint_discovery.yaml)
seed = 0
image_px = 96
fov_deg = 30.0
diameter_m = 0.25
camera_radius_m = 0.6
elevation_min_deg = 10.0
elevation_max_deg = 60.0
max_dazimuth_deg = 60.0
seg_classes = ["duck", "teddy", "lego", "soccerball", "bunny", "random_000"]
views_per_class = 60
test_views_per_class = 20
val_views_per_class = 20
cp_train_images = 600
cp_test_images = 150
cp_val_images = 150
cp_max_instances = 7
cp_scale_min = 0.35
cp_scale_max = 0.8
cp_min_area_px = 20
seg_widths = [12, 24, 48, 96]
seg_steps = 5000
seg_batch = 6
seg_lr = 0.01
seg_heat_weight = 0.0
seg_sigma_px = 3.0
seg_vote_threshs = [3, 10, 20, 40]
seg_scores = ["votes", "class"]
seg_nms_px = 7
kp_classes = ["duck", "teddy", "bunny"]
kp_train_pairs = 150
kp_val_pairs = 30
kp_test_pairs = 40
kp_input_px = 64
kp_crop_margin = 0.1
n_kp = 10
kp_width = 32
kp_steps = 2400
kp_seeds = 3
kp_batch = 4
kp_lr = 0.003
loss_pose = 1.0
loss_con = 10.0
loss_sep = 100.0
loss_sill = 2.0
loss_variance = 0.5
loss_depth = 1.0
sep_delta = 0.001
pose_noise = 0.01
pose_noise_small = 0.001
occlusion_rate = 0.25
distinct_tol_m = 0.01
orb_patch_px = 15
ransac_max_error_m = 0.01
train_threads = 1
train_workers = 2

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from kpwork import params, report
from kpwork.stages import keypoint_discovery as kd

STEM = "09_keypoint_discovery"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
stage = report.Stage(STEM, P)
S = kd.setup(P)
pd.set_option("display.precision", 3)
print(stage.describe())

# %% [markdown]
# ## 1. Object views, copy-paste composites (Algorithm 1) and view pairs
#
# Every object is scaled to one bounding-box diagonal (`diameter_m`, shoe-sized) and seen by
# cameras on a sphere about its centre, each view over its own random backdrop. A composite
# takes 1 to `cp_max_instances` views: the first is the background and first instance, each
# later object is cut out by its mask, scaled, placed and pasted over, and the earlier masks
# lose what it covers (seed 003's Algorithm 1). Training, validation and test composites draw
# from separate views. Masks are COCO RLE through pycocotools. Each keypoint class also gets
# training, validation and test pairs: two cameras on the sphere, the second within
# `max_dazimuth_deg` of the first, with `T_R_L = T_W_R^-1 T_W_L`; the net reads a square crop
# about the object's mask at `kp_input_px`, and the depth loss's sphere is the object's
# (centre distance and radius, known from the capture as seed 003's reconstruction gives them).

# %%
views = kd.render_views(S, P.views_per_class, S.rng)
test_views = kd.render_views(S, P.test_views_per_class, S.rng)
val_views = kd.render_views(S, P.val_views_per_class, S.rng)
comps = kd.copy_paste(S, views, P.cp_train_images, S.rng)
test_comps = kd.copy_paste(S, test_views, P.cp_test_images, S.rng)
val_comps = kd.copy_paste(S, val_views, P.cp_val_images, S.rng)
train_pairs = kd.render_pairs(S, P.kp_train_pairs, S.rng)
val_pairs = kd.render_pairs(S, P.kp_val_pairs, S.rng)
test_pairs = kd.render_pairs(S, P.kp_test_pairs, S.rng)
ps_train, ps_val = kd.pair_set(S, train_pairs), kd.pair_set(S, val_pairs)
fig = report.image_grid(
    [kd.overlay(c.rgb, c.masks) for c in comps[:8]],
    [f"{len(c.classes)} instances" for c in comps[:8]],
    cols=8,
)
stage.figure(fig, "copy_paste")
pd.Series(
    {
        f"{name} {what}": n
        for name, cs in (("train", comps), ("val", val_comps), ("test", test_comps))
        for what, n in (("images", len(cs)), ("instances", sum(len(c.classes) for c in cs)))
    }
)

# %% [markdown]
# ## 2. The trainings
#
# The segmenter and every keypoint net train for fixed step counts, `train_workers` at a
# time, each in its own process on `train_threads` threads from its own seed. The segmenter
# is a small U-Net that predicts each pixel's class, a heat map at each instance's centroid
# and the offset from the pixel to it (Panoptic-DeepLab's outputs; Mask R-CNN is not available
# without torchvision). The keypoint trainings: `table8` (seed 003's best weights) from
# `kp_seeds` seeds, and at the first seed without the depth loss (Table 4), without the
# separation loss (Table 5), with the pose weight doubled and with the smaller Procrustes
# noise (Table 6), and with the occlusion augmentation (section 4.5: a quarter of the object
# blanked in `occlusion_rate` of the views).

# %%
seg, runs = kd.train_all(S, comps, ps_train)
pd.DataFrame(
    {
        "steps": [seg.steps_done] + [r.steps_done for r in runs.values()],
        "train_s": [seg.train_s] + [r.train_s for r in runs.values()],
    },
    index=["segmenter", *runs],
)

# %% [markdown]
# ## 3. The segmenter's decoding, chosen on validation composites
#
# Instances are decoded from the offsets: each foreground pixel votes for its instance's
# centre, centres are the vote map's peaks above a threshold, and each pixel joins the centre
# nearest to its vote. The threshold (`seg_vote_threshs`), the score COCO ranks instances by
# (`seg_scores`) and whether the output is averaged with the mirrored pass of the mirrored image
# (`flip`, the flips the net trained with) are chosen here, by segm AP on the validation
# composites; the test composites are read once, in section 5.

# %%
decoding, vote_thresh, seg_score, seg_flip = kd.decoding_table(S, seg.net, val_comps)
print(
    f"chosen on validation: vote threshold {vote_thresh}, score {seg_score!r}, "
    f"mirrored pass {seg_flip}"
)
decoding

# %% [markdown]
# ## 4. Keypoint ablations on validation pairs
#
# Every run on the validation pairs; each ablation's difference from the mean of Table 8's
# seeds, `within` or `beyond` two standard deviations of those seeds. The augmentation's effect
# is read on validation pairs with a quarter of every object blanked. Table 8's net is also
# scored on a fifth of its own training pairs: an error there as high as on validation says
# the training is short of steps rather than of data.

# %%
evals = kd.evaluate_runs(S, runs, ps_val)
ev_train = kd.kn.evaluate(
    runs["table8"].net, kd.every(ps_train, 5), S.renderer.K, P.image_px, kd.loss_config(P, {})
)
ablation = pd.DataFrame(
    [kd.summarise(n, runs[n], evals[n], P.distinct_tol_m) for n in runs]
).set_index("run")
seed_runs = [n for n in runs if n.startswith("table8")]
spread = kd.against_seeds(ablation, seed_runs)
ps_occ = kd.occluded(ps_val, P.seed)
occ = pd.Series(
    {
        n: np.median(
            kd.kn.evaluate(runs[n].net, ps_occ, S.renderer.K, P.image_px, kd.loss_config(P, {}))[
                "rot_err_deg"
            ]
        )
        for n in (*seed_runs, "occlusion_aug")
    },
    name="rot_err_deg_median, occluded val",
)
fig = kd.loss_curves({n: r.history for n, r in runs.items()}, ["con", "pose", "sep", "depth"])
stage.figure(fig, "loss_curves")
ablation

# %%
pd.Series(
    {
        "training pairs": np.median(ev_train["rot_err_deg"]),
        "validation pairs": ablation.loc["table8", "rot_err_deg_median"],
    },
    name="table8 rot_err_deg_median",
)

# %%
spread

# %%
occ

# %% [markdown]
# ### Beside the seed's tables
#
# Table 4 (depth loss after 250 / 3K / 5K iterations: with 206.8 / 0 / 0, without 4.99e5 /
# 6.66e7 / 1.89e8), Table 5 (with / without separation: multi-view 0.053 / 0.050, pose 0.599 /
# 0.600, separation 1.0e-3 / 5.3e-3) and Table 6 (pose loss 0.208 at pose 1, noise 0.01;
# 0.330 at noise 0.001; 0.407 at pose 2) are in the seed's own units and data; the rows above
# are the same contrasts on these objects, at `kp_steps` steps. The training depth loss, with
# and without its term, at the first logged steps, the middle and the end:

# %%
hist = {n: pd.DataFrame(runs[n].history).set_index("step")["depth"] for n in ("table8", "no_depth")}
marks = sorted(
    {
        min(hist["table8"].index, key=lambda s, f=f: abs(s - f * P.kp_steps))
        for f in (0.0, 0.05, 0.6, 1.0)
    }
)
pd.DataFrame(
    {"with depth loss": hist["table8"].loc[marks], "without": hist["no_depth"].loc[marks]}
).rename_axis("step (train depth loss)")

# %% [markdown]
# ## 5. Held-out test sets, read once: segmenter and keypoints against the baseline
#
# The segmenter with the decoding chosen above on the test composites and on the single-object
# views of the test pairs, beside seed 003's Tables 2 and 3. Table 8's net (the first seed) on
# the test pairs: the rotation recovered by Procrustes from the two views' keypoints against
# the true `R_R_L`, with the renders' masks, with the segmenter's, and with the keypoints'
# pixels lifted by the depth images instead of the net's depths; the baseline matches ORB
# corners inside the same masks, lifts them with the depth images and fits the rigid transform
# with pycolmap's LO-RANSAC (a pair where it finds none counts as 180°).

# %%
dec = (vote_thresh, seg_score, seg_flip)
pred = kd.segment(S, seg.net, np.stack([c.rgb for c in test_comps]), *dec)
scores = kd.coco_scores(S, [c.masks for c in test_comps], [c.classes for c in test_comps], pred)
pred_l = kd.segment(S, seg.net, np.stack([p[0].rgb for p in test_pairs]), *dec)
pred_r = kd.segment(S, seg.net, np.stack([p[1].rgb for p in test_pairs]), *dec)
pair_scores = kd.coco_scores(
    S, [p[0].mask[None] for p in test_pairs], [np.array([p[0].cls]) for p in test_pairs], pred_l
)
fig = report.image_grid(
    [kd.overlay(c.rgb, p.masks) for c, p in zip(test_comps[:8], pred[:8], strict=False)],
    [
        f"{len(p.masks)} found / {len(c.classes)}"
        for c, p in zip(test_comps[:8], pred[:8], strict=False)
    ],
    cols=8,
)
stage.figure(fig, "segmentation")
kd.coco_table(scores, kd.SEED_COCO)

# %%
pd.DataFrame(pair_scores).loc[["ap", "ap50", "ap75"]]

# %%
net = runs["table8"].net
ps_test = kd.pair_set(S, test_pairs)
ev_test = kd.kn.evaluate(net, ps_test, S.renderer.K, P.image_px, kd.loss_config(P, {}))
seg_masks = kd.pair_masks_from_segmenter(pred_l, pred_r, (P.image_px, P.image_px))
ev_seg = kd.kn.evaluate(
    net, kd.pair_set(S, test_pairs, seg_masks), S.renderer.K, P.image_px, kd.loss_config(P, {})
)
lifted = kd.sensor_depth_study(S, test_pairs, ev_test)
oracle = kd.oracle_study(S, test_pairs, ps_test, P.seed)
base = kd.baseline(S, test_pairs)
base_filled = np.where(np.isnan(base), 180.0, base)
cls = np.array([p[0].cls for p in test_pairs])
test_table = pd.DataFrame(
    {
        "keypoints": ev_test["rot_err_deg"],
        "keypoints, segmenter masks": ev_seg["rot_err_deg"],
        "keypoints, depth image": lifted["rot_err_deg"],
        "ORB + depth + RANSAC": base_filled,
        "R = I": kd.identity_error_deg(ps_test),
        "oracle: true points": oracle,
        "class": [S.seg_names[c] for c in cls],
    }
)
test_table.groupby("class").median()

# %%
n_show = min(6, len(test_pairs))
fig = kd.keypoint_figure(
    test_pairs, ev_test["uv_l"], ev_test["uv_r"], [S.seg_names[c] for c in cls], n_show
)
stage.figure(fig, "keypoints")
fig, ax = plt.subplots(figsize=(5, 3.2))
ax.hist(
    [test_table["keypoints"], test_table["ORB + depth + RANSAC"]],
    bins=30,
    label=["keypoints", "ORB baseline"],
)
ax.set_xlabel("relative rotation error (deg)")
ax.legend()
stage.figure(fig, "rotation_error")

# %% [markdown]
# ## Conclusions
#
# The results block at the top holds this run's figures; `docs/findings/keypoint-discovery.md`
# keeps the default profile's at a recorded commit (3392545, 5000 segmenter and 2400
# keypoint steps: segm AP 0.791, bbox AP 0.735 on the test composites, 0.994 / 0.996 on the
# test pairs' single-object views; test rotation error median 25.2° against the ORB
# baseline's 23.7° and the 36.7° of answering no rotation; 9 distinct keypoints, 8 without the
# separation loss; training depth loss 1.6 early and 0 at the end, with and without its term).
#
# - The segmenter, decoded from its offsets' votes with the threshold, score and mirrored pass
#   chosen on validation composites, reaches about 0.93 of seed 003's segm AP on instances
#   most of which are COCO-small (segm AP on small instances 0.78 here, 0.145 in the seed's
#   Table 3); its figure still rises with the step count (0.675 at 1600 steps, 0.709 at 1800
#   with the mirrored pass, 0.740 at 2600, 0.791 at 5000).
# - The read-out is exact (true surface points through the same crops and code: 0.004°), so
#   the keypoints' error is the net's. Table 8's net errs nearly as much on its own training
#   pairs as on unseen ones (24.7 against 28.0°): the training is short of steps (2400 here,
#   200K in the seed; 1600 steps gave 30.8°, beyond the seeds' spread of 0.7°); even the same
#   net trained with the true keypoints needs thousands of steps (findings). It recovers the
#   rotation better than no answer but worse than ORB matches lifted with the depth images.
# - In validation rotation error only the occlusion augmentation (worse, by 5°) lies beyond two
#   standard deviations of Table 8's three seeds; the doubled pose weight, beyond them at
#   1600 steps, is within them at 2400, and the smaller Procrustes noise gives a lower pose
#   loss by construction.
# - Table 4's contrast did not appear: the depth loss is measured (1.6 early in both runs) and
#   falls to 0 without its term too, consistency through `T_R_L` fixing the depths' scale.

# %% [markdown]
# ## Metrics
#
# Targets and paper anchors: `src/kpwork/assets/anchors.yaml`.

# %%
tab = ablation
metrics = {
    **{f"segm_{k}": v for k, v in scores["segm"].items()},
    **{f"bbox_{k}": v for k, v in scores["bbox"].items()},
    "segm_ap_pairs": pair_scores["segm"]["ap"],
    "bbox_ap_pairs": pair_scores["bbox"]["ap"],
    "seg_vote_thresh_chosen": vote_thresh,
    "seg_score_chosen": float(kd.sg.SCORES.index(seg_score)),
    "seg_flip_chosen": float(seg_flip),
    "val_segm_ap_chosen": float(decoding["segm_ap"].max()),
    "rel_rot_err_deg_median": float(np.median(ev_test["rot_err_deg"])),
    "rel_rot_err_deg_mean": float(np.mean(ev_test["rot_err_deg"])),
    "rel_rot_err_deg_median_segmasks": float(np.median(ev_seg["rot_err_deg"])),
    "rel_rot_err_deg_median_depth_image": float(np.median(lifted["rot_err_deg"])),
    "keypoint_depth_err_m_median": float(np.nanmedian(lifted["z_err_m"])),
    "rel_rot_err_deg_median_baseline": float(np.median(base_filled)),
    "rel_rot_err_deg_median_identity": float(test_table["R = I"].median()),
    "rel_rot_err_deg_median_oracle": float(np.median(oracle)),
    "train_rot_err_deg_median_table8": float(np.median(ev_train["rot_err_deg"])),
    "baseline_fail_rate": float(np.isnan(base).mean()),
    "consistency_px_median": float(np.median(ev_test["consistency_px"])),
    "distinct_keypoints": float(
        np.median([kd.kn.distinct_count(x, P.distinct_tol_m) for x in ev_test["X_l"]])
    ),
    "distinct_keypoints_without_sep": float(tab.loc["no_sep", "distinct_keypoints"]),
    "depth_loss_early_with": float(tab.loc["table8", "train_depth_early"]),
    "depth_loss_early_without": float(tab.loc["no_depth", "train_depth_early"]),
    "depth_loss_final_with": float(tab.loc["table8", "train_depth_final"]),
    "depth_loss_final_without": float(tab.loc["no_depth", "train_depth_final"]),
    **{f"val_rot_err_deg_median_{n}": float(tab.loc[n, "rot_err_deg_median"]) for n in tab.index},
    **{f"val_pose_loss_{n}": float(tab.loc[n, "val_pose"]) for n in tab.index},
    **{f"val_con_loss_{n}": float(tab.loc[n, "val_con"]) for n in tab.index},
    "val_rot_err_deg_median_seed_sd": float(tab.loc[seed_runs, "rot_err_deg_median"].std()),
    "ablations_beyond_seed_spread": float(
        (spread["rot_err_deg_median vs spread"] == "beyond").sum()
    ),
    "train_sep_loss_final_with": float(tab.loc["table8", "train_sep_final"]),
    "train_sep_loss_final_without": float(tab.loc["no_sep", "train_sep_final"]),
    **{f"occluded_val_rot_err_deg_median_{n}": float(v) for n, v in occ.items()},
    "seg_train_s": seg.train_s,
    "kp_train_s_per_run": float(np.mean([r.train_s for r in runs.values()])),
    "steps_planned_segmenter": float(P.seg_steps),
    "steps_done_segmenter": float(seg.steps_done),
    **{f"steps_planned_kp_{n}": float(P.kp_steps) for n in runs},
    **{f"steps_done_kp_{n}": float(r.steps_done) for n, r in runs.items()},
    **{f"nonfinite_steps_kp_{n}": float(r.nonfinite_steps) for n, r in runs.items()},
}
doc = stage.finish(metrics)
report.comparison_table(doc)
