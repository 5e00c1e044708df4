# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 08 · Locating an operator in the robot's workspace from several cameras
#
# Seed 001 calibrates surveillance cameras with a chessboard, detects an operator's COCO
# keypoints in each camera with an OpenPifPaf-based network, maps them into the robot's frame
# and scores the detector with OKS AP (AP50, AP75), PDJ and PCK / PCKh@0.5. It claims the pose
# is restored when only a subset of keypoints is visible or bodies overlap, and reports no
# number. Its next step, detecting hazardous situations between operator and robot, is built
# here as an extension (section 5).
#
# The cell: pybullet's humanoid driven by its motion clips beside a moving Panda, sometimes a
# second person, four distorted cameras calibrated from board views. Everything is scored
# against exact truth; person boxes come from the render's segmentation (a stand-in for a
# person detector, COCO's ground-truth-box protocol), every keypoint, 3D point and distance
# after them is estimated.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/08_operator_localisation.yaml)
seed = 0
workers = 2
image_width_px = 320
image_height_px = 240
fx_px = 250.0
k1 = -0.12
k2 = 0.02
intrinsics_spread = 0.03
n_cams = 4
cam_azimuths_deg = [25, 115, 205, 295]
cam_radius_m = 3.0
cam_height_m = 2.2
cell_cx_m = 0.9
target_z_m = 0.8
train_azimuth_gap_deg = 20.0
person_x_min_m = 0.6
person_x_max_m = 1.9
person_y_min_m = -1.2
person_y_max_m = 1.2
p_second = 0.4
train_p_second = 0.8
train_clips = ["walk", "run", "jump", "punch", "dance_a", "spin", "cartwheel"]
train_p_mix = 0.8
train_jitter_deg = 15.0
val_clips = ["kick"]
test_clips = ["dance_b", "spinkick"]
calib_views = 20
calib_square_m = 0.06
calib_near_m = 0.45
calib_far_m = 0.9
calib_base_views = 5
base_near_m = 1.5
base_far_m = 3.0
base_square_m = 0.2
n_train_frames = 2400
n_val_frames = 30
n_test_frames = 60
crop_px = 96
crop_pad = 1.1
net_width = 24
antialias = True
train_steps = 3000
batch_size = 32
lr = 0.003
sigma_cells = 1.0
train_threads = 2
train_time_limit_s = 1500.0
score_ladder = [0, 0.1, 0.2, 0.4]
reproj_ladder_px = [2, 3, 4, 6]
heatmap_peaks = 3
noise_ladder_px = [0, 0.5, 1, 2, 4]
iso_v_h_mps = 1.6
iso_v_r_mps = 0.5
iso_t_r_s = 0.1
iso_t_s_s = 0.3
iso_stop_m = 0.1
iso_intrusion_m = 0.0
iso_z_r_m = 0.01
z_d_quantile = 0.99
z_d_near_m = 1.5
monitor_limb_radius_m = 0.07
monitor_torso_radius_m = 0.15
monitor_head_radius_m = 0.12
n_approaches = 56
approach_fps = 10.0
approach_start_m = 2.2
approach_speed_mps = 1.2
approach_hold_frames = 3
approach_band_m = 0.15
timing_frames = 40

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from kpwork import operator_cell as oc
from kpwork import params, report
from kpwork import safety as sf
from kpwork.stages import operator_localisation as ol

STEM = "08_operator_localisation"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
S = ol.setup(P)
stage = report.Stage(STEM, P)
pd.set_option("display.precision", 3)
print(stage.describe())

# %% [markdown]
# ## 1. The cameras, calibrated from board views
#
# Each camera's intrinsics come from ChArUco views rendered through its own lens (OpenCV
# `calibrateCamera`, k3 held at zero); its pose in the robot base frame from views of a large
# board at surveyed base-frame poses (`calibration.camera_to_base`, notebook 01's method). The
# true cameras only score the result; every 3D figure below uses the calibrated ones.

# %%
cams, calib = ol.calibrate_rig(P, S)
calib

# %% [markdown]
# ## 2. Renders and the 2D keypoint net
#
# Training people come from renders of the training clips through random cameras around the
# cell, none within `train_azimuth_gap_deg` of a rig camera; validation and test frames are the
# rig's views of other clips. The net is a compact top-down heatmap U-net on person crops
# (`kpwork.posenet`): several people of free poses need one crop per person, which the
# whole-frame detector of notebook 04 (fixed keypoints of one rigid robot) does not do.
# The validation, test and safety-approach frames need no net: they render in the background
# while it trains (on `train_threads` threads, the renders on the other cores).

# %%
data = ol.render_sets(P, S)
cell = oc.Cell()
apps = ol.plan_approaches(P, S, cell, np.random.default_rng(P.seed + 4))  # section 5's walks
later = ol.start_renders(P, S, apps)  # validation, test and approach frames, while the net trains
det, log = ol.train_detector(P, S, data)
data.val, data.test, app_views = later.result()
fig, ax = plt.subplots(figsize=(5, 3))
ax.semilogy(log["step"], log["loss"])
ax.set_xlabel("step")
ax.set_ylabel("heatmap loss (smoothed)")
stage.figure(fig, "loss")
print(
    f"{len(data.patches.images)} training people, rendered in {data.train_render_s:.0f} s; "
    f"{log['steps_done']} of {log['steps_planned']} steps in {log['train_s']:.0f} s "
    f"({log['ms_per_step']:.0f} ms a step)"
)

# %% [markdown]
# ## 3. 2D keypoints on held-out clips and camera poses
#
# OKS AP with pycocotools and the COCO sigmas, PDJ@0.05 of the box diagonal, PCK@0.5 of each
# keypoint's limb segment and PCKh@0.5 of the head segment (neck to head top), over every
# keypoint COCO labels (flag > 0: seen, or hidden but inside the image).

# %%
rec = ol.records(data.test.views)
pred, peaks = ol.detect(det, rec, P.heatmap_peaks)
cam_tab = ol.per_camera(rec, pred, [c.name for c in cams])
cam_tab

# %%
ol.per_keypoint(rec, pred)

# %%
ol.by_crowding(rec, pred)

# %%
frame = int(rec.groupby("frame").size().idxmax())
stage.figure(ol.fig_detections(data.test.views, rec, pred, frame), "detections")

# %% [markdown]
# ## 4. Triangulation into the robot base frame
#
# Linear: every camera's detection, equal weights (N-view DLT on undistorted coordinates).
# Top1: weighted by the heatmap's confidence, detections below a score threshold left out
# while two views remain (a point keeps its two best views, so every threshold is scored on
# the same points), and per keypoint the camera with the largest reprojection error dropped
# while it exceeds a threshold. Robust: each heat map's `heatmap_peaks` strongest local
# maxima, every pair of views and peaks triangulated and backed by the peaks of the other
# views within the reprojection threshold; the best-backed peaks are solved together (a wrong
# strongest peak, the other person's limb or the mirrored one, loses to a weaker peak the
# other views agree with; with two cameras, to the pair that meets the epipolar constraint);
# top1 where no pair agrees. Both thresholds are chosen on the validation frames, by the
# MPJPE averaged over 2, 3 and 4 cameras. Refined: the robust variant's observations, then
# Gauss-Newton on their score-weighted reprojection error. MPJPE is averaged over every
# subset of 2, 3 and 4 cameras.

# %%
val_rec = ol.records(data.val.views)
val_pred, val_peaks = ol.detect(det, val_rec, P.heatmap_peaks)
val_people = ol.people_3d(val_rec, val_pred, len(cams), val_peaks)
reproj_px, min_score, robust_tab = ol.choose_robust(P, cams, val_people)
print(f"chosen on validation: reprojection {reproj_px:g} px, score {min_score:g}")
robust_tab.pivot(index="min_score", columns="max_reproj_px", values="mpjpe_mm")

# %%
people = ol.people_3d(rec, pred, len(cams), peaks)
tabs = [ol.mpjpe_table(cams, people, m, reproj_px, min_score).assign(method=m) for m in ol.METHODS]
mp = pd.concat(tabs)
mp.groupby(["method", "cams"]).mpjpe_mm.mean().unstack()

# %%
noise = ol.noise_table(P, cams, people, np.random.default_rng(P.seed + 3))
occ = ol.occluded_mpjpe(cams, people, reproj_px, min_score)
stage.figure(ol.fig_mpjpe(mp, noise), "mpjpe")
print(occ)
noise

# %% [markdown]
# The same triangulation brought back into each view: every camera's keypoints replaced by
# the projections of the robust all-camera 3D points (the other cameras' evidence, which a
# multi-camera monitor has), scored like the detector's above.

# %%
pred_mv = ol.reprojected_2d(cams, rec, pred, people, reproj_px, min_score)
cam_tab_mv = ol.per_camera(rec, pred_mv, [c.name for c in cams])
ol.by_crowding(rec, pred_mv)

# %%
best = people[0]
X0 = ol.triangulate(cams, best, range(len(cams)), "robust", reproj_px, min_score)
stage.figure(ol.fig_skeleton_3d(X0, best.P), "skeleton")
stage.figure(ol.fig_cell(S, cams, [p.P for p in people if p.frame == frame]), "cell")

# %% [markdown]
# ## 5. Safety monitor (an extension beyond seed 001)
#
# The operator's body is capsules between triangulated keypoints; its distance to the Panda's
# collision shapes comes from pybullet `getClosestPoints`. ISO/TS 15066 sets the protective
# separation distance S_p = S_h + S_r + S_s + C + Z_d + Z_r; the terms below come from params,
# except Z_d, the monitor's own sensing uncertainty, measured on the validation frames (the
# `z_d_quantile` quantile of how far the monitor's distance exceeds the true one). The truth is
# the distance between the humanoid's and the robot's collision shapes; an approach is
# hazardous when it falls below S_p without Z_d, and the monitor alarms below S_p.

# %%
zd, zd_tab = ol.z_d_validation(P, S, cell, det, cams, data.val, reproj_px, min_score)
iso = pd.Series({**S.iso, "Z_d": zd["z_d_m"], "S_p with Z_d": S.iso["S_p"] + zd["z_d_m"]}, name="m")
print(zd)
iso.to_frame()

# %%
ol.run_approaches(P, S, cell, det, cams, apps, app_views, reproj_px, min_score)
safety = pd.DataFrame(
    {
        "detector": sf.score_approaches(
            [a.d_est for a in apps], [a.d_true for a in apps], S.iso["S_p"], zd["z_d_m"]
        ),
        "true keypoints": sf.score_approaches(
            [a.d_truth_kp for a in apps],
            [a.d_true for a in apps],
            S.iso["S_p"],
            zd["z_d_truth_kp_m"],
        ),
    }
)
stage.figure(ol.fig_distances(apps, S.iso["S_p"], zd["z_d_m"]), "distances")
safety

# %% [markdown]
# ## 6. Speed
#
# One frame after the render: every camera's person crops through the net in one batch,
# robust triangulation and the capsule distances, timed on `timing_frames` test frames
# (frames/s at the median frame time: other jobs on the two cores stall single frames).

# %%
fps = ol.pipeline_fps(det, cams, cell, P, data.test.views, data.test.states, reproj_px, min_score)
print(
    f"pipeline: {fps['fps']:.1f} frames/s at the median frame time, {fps['fps_mean']:.1f} at the mean"
)

# %% [markdown]
# ## Metrics
#
# Targets and paper anchors: `src/kpwork/assets/anchors.yaml`.

# %%
g = mp.groupby(["method", "cams"]).mpjpe_mm.mean()
allc = ol.scores_2d(rec, pred)
sd, st = safety["detector"], safety["true keypoints"]
metrics = {
    "oks_ap_2d": float(cam_tab.oks_ap.mean()),
    "oks_ap50_2d": float(cam_tab.oks_ap50.mean()),
    "oks_ap75_2d": float(cam_tab.oks_ap75.mean()),
    "oks_ap_2d_min_cam": float(cam_tab.oks_ap.min()),
    "oks_ap_2d_pooled": allc["oks_ap"],
    "oks_ap_2d_multiview": float(cam_tab_mv.oks_ap.mean()),
    "oks_ap50_2d_multiview": float(cam_tab_mv.oks_ap50.mean()),
    "oks_ap75_2d_multiview": float(cam_tab_mv.oks_ap75.mean()),
    "pdj_005_multiview": ol.scores_2d(rec, pred_mv)["pdj_005"],
    "pdj_005": allc["pdj_005"],
    "pck_seg_05": allc["pck_seg_05"],
    "pckh_05": allc["pckh_05"],
    "err_median_px": allc["err_median_px"],
    "err_mean_px": allc["err_mean_px"],
    **{f"oks_ap_{c}": float(v) for c, v in cam_tab.oks_ap.items()},
    **{f"mpjpe_mm_{n}cams": float(g["robust", n]) for n in range(2, len(cams) + 1)},
    **{f"mpjpe_mm_{n}cams_linear": float(g["linear", n]) for n in range(2, len(cams) + 1)},
    **{f"mpjpe_mm_{n}cams_top1": float(g["top1", n]) for n in range(2, len(cams) + 1)},
    **{f"mpjpe_mm_{n}cams_refined": float(g["refined", n]) for n in range(2, len(cams) + 1)},
    "triangulated_frac_4cams": float(
        mp.query(f"method == 'robust' and cams == {len(cams)}").valid.mean()
    ),
    **occ,
    "robust_reproj_px": reproj_px,
    "robust_min_score": min_score,
    **{
        f"mpjpe_mm_noise{s:g}px".replace(".", "p"): float(m)
        for s, m in zip(noise.noise_px, noise.mpjpe_mm, strict=True)
    },
    "safety_missed_alarms": sd.missed_alarms,
    "safety_false_alarm_rate": sd.false_alarm_rate,
    "safety_latency_frames_mean": sd.latency_frames_mean,
    "safety_approaches": float(len(apps)),
    "safety_hazardous": sd.n_hazardous,
    "safety_missed_alarms_truth_kp": st.missed_alarms,
    "safety_false_alarm_rate_truth_kp": st.false_alarm_rate,
    "safety_latency_frames_mean_truth_kp": st.latency_frames_mean,
    "safety_s_p_m": S.iso["S_p"],
    "safety_z_d_m": zd["z_d_m"],
    "safety_z_d_truth_kp_m": zd["z_d_truth_kp_m"],
    "pipeline_fps": fps["fps"],
    "pipeline_fps_mean": fps["fps_mean"],
    "train_s": log["train_s"],
    "train_ms_per_step": log["ms_per_step"],
    "train_render_s": data.train_render_s,
    "steps_planned": float(log["steps_planned"]),
    "steps_done": float(log["steps_done"]),
    "train_people": float(len(data.patches.images)),
    "calib_fx_rel_err_max": float(calib.fx_rel_err.max()),
    "calib_trans_err_mm_max": float(calib.trans_err_mm.max()),
    "calib_centre_err_mm_max": float(calib.centre_err_mm.max()),
    "calib_rot_err_deg_max": float(calib.rot_err_deg.max()),
}
metrics["cpu_s"] = (
    ol.cpu_seconds()
)  # this kernel and its finished workers: the work, whatever else the machine ran
cell.close()
doc = stage.finish(metrics)
report.comparison_table(doc)

# %% [markdown]
# ## Conclusions
#
# Default profile (one training, one seed; `reference/default/08_operator_localisation.json`;
# the validation studies behind the choices: `docs/findings/operator-localisation.md`):
#
# - **Calibration from boards works at 320 × 240, and is not what limits 3D.** Focal lengths
#   within 0.5 %, camera centres within 7–11 mm (along each camera's axis, following its focal
#   error); the true projections triangulated through the calibrated cameras land 1.5 mm from
#   the truth with four cameras and 1.7 mm with two, and 1 px of pixel noise costs 13 mm with
#   four cameras, 21 mm with two.
# - **The 2D net is still the bottleneck.** On held-out clips and camera poses the crop net
#   (96-px crops of 1.1 times the person's box, width 24, 2400 training renders with limbs
#   mixed across the training clips and a second person in 80 % of them, 3000 steps) reaches
#   OKS AP 0.89 (AP50 0.99, AP75 0.96), PDJ@0.05 0.96, PCKh@0.5 0.97, median error 0.8 px;
#   the AP ≥ 0.90 is not met. People alone in the view or beside another box score
#   0.93, and those whose box overlaps another's 0.75: the crop holds two bodies, and that is
#   the loss left. Every keypoint's median is 0.6–1.0 px; the tail is the right limbs' (p95
#   of the right wrist 38 px, knee 23). On validation only more arithmetic at the fine levels
#   (more channels, more steps, more pixels per person) helped: the tighter crop 0.78 → 0.81,
#   width 16 → 24 and more steps before it; more renders, a higher rate, smaller batches,
#   capacity at the coarse levels, averaged weights or less crop jitter did not.
# - **Choosing among each heat map's peaks by their agreement in 3D pays with every camera
#   count.** A wrong strongest peak usually leaves a weaker one at the right place: robust
#   MPJPE 16.0 mm with four cameras (20.0 with the strongest peaks alone, 38.3 linear), 22.3
#   with three, 43.6 with two (49.5, 51.4); thresholds chosen on validation. Both of the
#   issue's bars are met (30 mm with four cameras, 50 mm with two). Keypoints another body
#   hides in some camera come out at 18 mm, above the average: seed 001's claim that a pose
#   is restored under partial visibility holds in that sense, at a cost it does not quantify.
# - **The rig gives 2D back.** The robust four-camera points projected into each view score
#   OKS AP 0.97 (AP75 1.00; overlapping people 0.96): the other cameras' evidence, which a
#   multi-camera monitor has; the detector's own 0.89 is the figure the bar reads.
# - **The safety monitor meets its bars**, because ISO/TS 15066's Z_d takes the 3D error in:
#   Z_d, measured on validation, is 0.077 m for the detector-fed monitor (0.072 m fed by true
#   keypoints), and over 56 approaches (28 hazardous) it missed no alarm and raised no false
#   one, alarming about two thirds of a frame before the true crossing on average. Those
#   verdicts hold outside the ±0.15 m band around S_p that the approaches avoid.
# - **Speed.** After the render, a frame (four cameras' crops, their peaks, triangulation,
#   distances) runs at 33 frames/s at the median frame time (27 at the mean). The validation,
#   test and approach frames render while the net trains; the whole stage took 841 s
#   (1443 CPU-s) on two quiet cores, the training 755 s of it (252 ms a step): inside the
#   15-minute bar on this CPU, not on one a third slower.
