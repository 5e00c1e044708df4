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
seg_classes = "duck, teddy, lego, soccerball, bunny, random_000"
views_per_class = 60
test_views_per_class = 20
cp_train_images = 600
cp_test_images = 150
cp_max_instances = 7
cp_scale_min = 0.35
cp_scale_max = 0.8
cp_min_area_px = 20
seg_widths = "12, 24, 48, 96"
seg_steps = 500
seg_batch = 6
seg_lr = 0.003
seg_heat_weight = 10.0
seg_sigma_px = 3.0
seg_peak_thresh = 0.1
seg_nms_px = 7
kp_classes = "duck, teddy, bunny"
kp_train_pairs = 150
kp_val_pairs = 30
kp_test_pairs = 40
kp_input_px = 64
n_kp = 10
kp_width = 32
kp_steps = 1000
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
# ## 1. Object views and copy-paste composites (Algorithm 1)
#
# Every object is scaled to one bounding-box diagonal (`diameter_m`, shoe-sized) and seen by
# cameras on a sphere about its centre, each view over its own random backdrop. A composite
# takes 1 to `cp_max_instances` views: the first is the background and first instance, each
# later object is cut out by its mask, scaled, placed and pasted over, and the earlier masks
# lose what it covers (seed 003's Algorithm 1). Training and test composites draw from
# separate views. Masks are COCO RLE through pycocotools.

# %%
views = kd.render_views(S, P.views_per_class, S.rng)
test_views = kd.render_views(S, P.test_views_per_class, S.rng)
comps = kd.copy_paste(S, views, P.cp_train_images, S.rng)
test_comps = kd.copy_paste(S, test_views, P.cp_test_images, S.rng)
fig = report.image_grid(
    [kd.overlay(c.rgb, c.masks) for c in comps[:8]],
    [f"{len(c.classes)} instances" for c in comps[:8]],
    cols=8,
)
stage.figure(fig, "copy_paste")
pd.Series(
    {
        "train images": len(comps),
        "train instances": sum(len(c.classes) for c in comps),
        "test images": len(test_comps),
        "test instances": sum(len(c.classes) for c in test_comps),
    }
)

# %% [markdown]
# ## 2. Instance segmentation
#
# A small U-Net predicts each pixel's class, a heat map peaking at each instance's centroid and
# the offset from the pixel to it; instances are the peaks, each foreground pixel joining the
# peak its offset points nearest to (Panoptic-DeepLab's grouping; Mask R-CNN is not available
# without torchvision). Scored by COCOeval on the held-out composites and on the single-object
# pair images the keypoint net reads, beside seed 003's Tables 2 and 3.

# %%
seg = kd.train_segmenter(S, comps)
pred = kd.segment(S, seg.net, np.stack([c.rgb for c in test_comps]))
scores = kd.coco_scores(S, [c.masks for c in test_comps], [c.classes for c in test_comps], pred)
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

# %% [markdown]
# ## 3. Pairs for keypoint discovery
#
# Each keypoint class gets training, validation and test pairs: two cameras on the sphere, the
# second within `max_dazimuth_deg` of the first, with `T_R_L = T_W_R^-1 T_W_L`. The net reads
# the masked view at `kp_input_px`; the depth loss's sphere is the object's (centre distance and
# radius, known from the capture as seed 003's reconstruction gives them). The segmenter is
# scored on the test pairs' views too.

# %%
train_pairs = kd.render_pairs(S, P.kp_train_pairs, S.rng)
val_pairs = kd.render_pairs(S, P.kp_val_pairs, S.rng)
test_pairs = kd.render_pairs(S, P.kp_test_pairs, S.rng)
ps_train, ps_val = kd.pair_set(S, train_pairs), kd.pair_set(S, val_pairs)
pred_l = kd.segment(S, seg.net, np.stack([p[0].rgb for p in test_pairs]))
pred_r = kd.segment(S, seg.net, np.stack([p[1].rgb for p in test_pairs]))
pair_scores = kd.coco_scores(
    S, [p[0].mask[None] for p in test_pairs], [np.array([p[0].cls]) for p in test_pairs], pred_l
)
pd.DataFrame(pair_scores).loc[["ap", "ap50", "ap75"]]

# %% [markdown]
# ## 4. Keypoint trainings: Table 8's run and the ablations
#
# Every training runs `kp_steps` steps from the same seed: `table8` (seed 003's best weights),
# without the depth loss (Table 4), without the separation loss (Table 5), with the pose
# weight doubled and with the smaller Procrustes noise (Table 6), and with the occlusion
# augmentation (section 4.5: a quarter of the object blanked in `occlusion_rate` of the
# views). Each is scored on the validation pairs, and the augmentation's effect on validation
# pairs with a quarter of every object blanked.

# %%
runs = {name: kd.train_keypoints(S, ps_train, name) for name in kd.ABLATIONS}
evals = {
    name: kd.kn.evaluate(
        r.net, ps_val, S.renderer.K, P.image_px, kd.loss_config(P, kd.ABLATIONS[name])
    )
    for name, r in runs.items()
}
ablation = pd.DataFrame(
    [kd.summarise(n, runs[n], evals[n], P.distinct_tol_m) for n in runs]
).set_index("run")
ps_occ = kd.occluded(ps_val, P.seed)
occ = pd.Series(
    {
        n: np.median(
            kd.kn.evaluate(runs[n].net, ps_occ, S.renderer.K, P.image_px, kd.loss_config(P, {}))[
                "rot_err_deg"
            ]
        )
        for n in ("table8", "occlusion_aug")
    },
    name="rot_err_deg_median, occluded val",
)
fig = kd.loss_curves({n: r.history for n, r in runs.items()}, ["con", "pose", "sep", "depth"])
stage.figure(fig, "loss_curves")
ablation

# %%
occ

# %% [markdown]
# ### Beside the seed's tables
#
# Table 4 (depth loss after 250 / 3K / 5K iterations: with 206.8 / 0 / 0, without 4.99e5 /
# 6.66e7 / 1.89e8), Table 5 (with / without separation: multi-view 0.053 / 0.050, pose 0.599 /
# 0.600, separation 1.0e-3 / 5.3e-3) and Table 6 (pose loss 0.208 at pose 1, noise 0.01;
# 0.330 at noise 0.001; 0.407 at pose 2) are in the seed's own units and data; the rows above
# are the same contrasts on these objects, at `kp_steps` steps.

# %%
hist = {n: pd.DataFrame(runs[n].history).set_index("step")["depth"] for n in ("table8", "no_depth")}
marks = sorted(
    {
        min(hist["table8"].index, key=lambda s, f=f: abs(s - f * P.kp_steps))
        for f in (0.05, 0.6, 1.0)
    }
)
pd.DataFrame(
    {"with depth loss": hist["table8"].loc[marks], "without": hist["no_depth"].loc[marks]}
).rename_axis("step (train depth loss)")

# %% [markdown]
# ## 5. Held-out test pairs: keypoints against the classical baseline
#
# Table 8's net on the test pairs (read once, here): the rotation recovered by Procrustes from
# the two views' keypoints against the true `R_R_L`, with the renders' masks and with the
# segmenter's; the baseline matches ORB corners inside the same masks, lifts them with the
# depth images and fits the rigid transform with pycolmap's LO-RANSAC (a pair where it finds
# none counts as 180°).

# %%
net = runs["table8"].net
ev_test = kd.kn.evaluate(
    net, kd.pair_set(S, test_pairs), S.renderer.K, P.image_px, kd.loss_config(P, {})
)
seg_masks = kd.pair_masks_from_segmenter(pred_l, pred_r, (P.image_px, P.image_px))
ev_seg = kd.kn.evaluate(
    net, kd.pair_set(S, test_pairs, seg_masks), S.renderer.K, P.image_px, kd.loss_config(P, {})
)
base = kd.baseline(S, test_pairs)
base_filled = np.where(np.isnan(base), 180.0, base)
cls = np.array([p[0].cls for p in test_pairs])
test_table = pd.DataFrame(
    {
        "keypoints": ev_test["rot_err_deg"],
        "keypoints, segmenter masks": ev_seg["rot_err_deg"],
        "ORB + depth + RANSAC": base_filled,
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
# keeps the default profile's at a recorded commit (81bbd3d: segm AP 0.055, bbox AP 0.104;
# test rotation error median 29.8° against the ORB baseline's 16.5°; 9 distinct keypoints, 8
# without the separation loss; training depth loss 0 with and without its term).
#
# - The pipeline runs end to end on a CPU: Algorithm 1's composites in COCO RLE, a segmenter
#   trained from scratch and scored by COCOeval, keypoints discovered from pairs of known pose
#   alone and scored against exact rotations, the seed's ablations beside them.
# - At the default profile's step counts neither learned part is trained: the segmenter is far
#   below seed 003's Mask R-CNN (which started from ImageNet weights and 10000 images), and the
#   keypoints recover the relative rotation worse than ORB matches lifted with the depth image.
#   Both are bound by their step counts, not by a measured limit of the method.
# - Table 4's contrast did not appear: without the depth term, consistency through `T_R_L`
#   (whose translation fixes the scale) brought the depths into the object's sphere as fast
#   as with it.
# - The ablation rows are one training each and differ by a few degrees, within what a longer
#   training moves them: no ablation effect is shown.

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
    "rel_rot_err_deg_median": float(np.median(ev_test["rot_err_deg"])),
    "rel_rot_err_deg_mean": float(np.mean(ev_test["rot_err_deg"])),
    "rel_rot_err_deg_median_segmasks": float(np.median(ev_seg["rot_err_deg"])),
    "rel_rot_err_deg_median_baseline": float(np.median(base_filled)),
    "baseline_fail_rate": float(np.isnan(base).mean()),
    "consistency_px_median": float(np.median(ev_test["consistency_px"])),
    "distinct_keypoints": float(
        np.median([kd.kn.distinct_count(x, P.distinct_tol_m) for x in ev_test["X_l"]])
    ),
    "distinct_keypoints_without_sep": float(tab.loc["no_sep", "distinct_keypoints"]),
    "depth_loss_final_with": float(tab.loc["table8", "train_depth_final"]),
    "depth_loss_final_without": float(tab.loc["no_depth", "train_depth_final"]),
    **{f"val_rot_err_deg_median_{n}": float(tab.loc[n, "rot_err_deg_median"]) for n in tab.index},
    **{f"val_pose_loss_{n}": float(tab.loc[n, "val_pose"]) for n in tab.index},
    **{f"val_con_loss_{n}": float(tab.loc[n, "val_con"]) for n in tab.index},
    "train_sep_loss_final_with": float(tab.loc["table8", "train_sep_final"]),
    "train_sep_loss_final_without": float(tab.loc["no_sep", "train_sep_final"]),
    "occluded_val_rot_err_deg_median_noaug": float(occ["table8"]),
    "occluded_val_rot_err_deg_median_aug": float(occ["occlusion_aug"]),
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
