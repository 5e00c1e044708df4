# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 06 · Why solvePnP failed the docking study
#
# Seed 004 docked a mobile robot on a board of three logos seen by a Logitech C920 at 960×720. A
# Faster R-CNN returned each logo's axis-aligned box; the upper-left and lower-right box corners
# (six image points) and the measured 3D logo corners went to OpenCV `solvePnP` (ITERATIVE, P3P,
# EPnP), 15 images at each of six locations. y and z came out right, lateral x was wrong by
# 10–50 cm, systematically, and ITERATIVE flipped the signs of all three axes. The authors could
# not find the cause and the robot never docked.
#
# This notebook rebuilds the scene in pybullet (boxes from real segmentation masks), reproduces
# their Fig. 2, tests each candidate cause on its own, and ends with a verdict, a remedies table
# and the estimator `kpwork.pose.solve_pnp_recommended` that notebook 07's docking will use.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/06_solvepnp_failure.yaml)
seed = 0
image_width_px = 960
image_height_px = 720
fx_px = 935.0
fy_px = 933.0
cx_px = 482.0
cy_px = 357.5
k1 = 0.08
k2 = -0.2
p1 = 0.001
p2 = -0.0005
k3 = 0.0
board_w_m = 0.2
board_h_m = 0.15
logo_w_m = 0.09
logo_h_m = 0.03
board_top_m = 0.47
raised_logo = 1
raise_m = 0.02
cam_height_m = 0.45
cam_pitch_deg = 0.0
loc_lateral_m = [0.0, 0.05, -0.2, -0.45, 0.2, 0.45]
loc_range_m = [0.5, 1.5, 0.7, 1.3, 0.7, 1.3]
loc_yaw_offset_deg = [0, 0, 0, 0, 0, 0]
images_per_location = 15
jitter_m = 0.002
jitter_deg = 0.2
detector_noise_px = 2.0
draws_per_image = 4
raise_ladder_m = [0, 0.002, 0.005, 0.01, 0.02, 0.05]
study_draws = 100
distance_ladder_m = [0.5, 0.75, 1.0, 1.5, 2.0]
noise_ladder_px = [1, 2, 4]
scale_ladder = [0.5, 1, 2]
autofocus_focal_rel = 0.03
recal_focal_rel = 0.01
recal_k1_delta = 0.05
pp_offset_px = 10.0
colmap_max_error_px = 12.0
mc_trials = 1000
mc_noise_min_px = 1.0
mc_noise_max_px = 4.0
mc_range_min_m = 0.4
mc_range_max_m = 1.6
mc_lateral_frac = 0.4
mc_yaw_jitter_deg = 5.0
crlb_trials = 500
rec_target = "raised"
rec_points = "corners"
fig2_sweep_draws = 60
fig2_sweep_images = 3
fig2_input_px = 512
fig2_base_offset_m = 0.18
fig2_heading_max_deg = 10.0
fig2_min_rate = 0.5

# %%
import numpy as np
import pandas as pd

from kpwork import docking as dk
from kpwork import params, report
from kpwork.stages import solvepnp_failure as study

STEM = "06_solvepnp_failure"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
S = study.setup(P)
stage = report.Stage(STEM, P)
rng = np.random.default_rng(P.seed)
pd.set_option("display.precision", 2)
pd.set_option("display.max_rows", 100)  # section 7 tabulates 80 sets of causes
print(stage.describe())

# %% [markdown]
# ## 1. The scene
#
# The board (origin at its upper-left corner, seed 004's `K_logo`: x right, y down, z into the
# board) carries three logos; in seed 004's second experiment, the one Fig. 2 shows, the
# upper-right logo was raised off the board. The camera rides on a husky, just below the board's
# top edge (seed 004's ground-truth y offsets were small), at the six locations, each facing the
# board centre. Every image jitters the parked base by a few millimetres; each logo's box is the
# axis-aligned box of its segmentation mask. The table checks the rendered boxes against the
# boxes of the projected logo outlines, which the Monte-Carlo studies use instead of renders.

# %%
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
shots_coplanar = dk.render_shots(
    S.coplanar,
    S.camera,
    S.T_base_cam,
    S.locations,
    P.images_per_location,
    P.jitter_m,
    P.jitter_deg,
    rng,
)
first = [s for s in shots if s.rgb is not None]
fig = report.image_grid(
    [s.rgb for s in first],
    [s.location for s in first],
    [s.boxes.reshape(-1, 2) for s in first],
    cols=3,
)
stage.figure(fig, "views")
study.box_check(S, shots)

# %% [markdown]
# ## 2. Seed 004's Fig. 2 in simulation
#
# Its pipeline exactly: raised logo, the six box corners with detector noise of
# `detector_noise_px`, ITERATIVE, P3P (OpenCV's P3P takes exactly four points, so it can only
# have been given four of the six; we pass the first four) and EPnP, and `tvec` read as the
# robot's position in `K_logo`. Ground truth (black) is the camera's position in the board frame.
# Seed 004 saw: every estimate on the negative-x side, lateral x off by 10–50 cm, y right,
# ITERATIVE point-reflected about the origin in almost all estimates, compact clusters.

# %%
box_views = dk.views_from_shots(shots, "box", S.camera, S.raised)
fig2 = dk.estimate_views(
    box_views,
    study.FIG2_METHODS,
    S.camera,
    S.raised,
    S.T_base_cam,
    P.detector_noise_px,
    1,
    rng,
    reading="tvec",
    progress=True,
)
fig = study.plot_fig2(fig2, "seed 004's pipeline in simulation: tvec read as the robot position")
stage.figure(fig, "fig2_reproduction")
repro = study.repro_metrics(fig2)
pd.Series(repro).to_frame("value")

# %%
study.table({"seed 004 pipeline": fig2}, ["method", "location"])

# %% [markdown]
# ## 3. The candidate causes, one at a time
#
# Each table holds lateral, range and yaw error (RMSE, and the lateral bias), and the flip rate
# (fraction of poses that put the board behind the camera, i.e. point-reflected). Errors are
# against the camera's true position in the board frame.
#
# ### 3a. How the result was read: `tvec` or −Rᵀt
#
# `tvec` is the board origin in camera coordinates; the camera's position in the board frame is
# −Rᵀt. With exact image points (the true projections of the six corners), no noise and every
# method, only the reading differs.

# %%
exact = dk.views_from_shots(shots, "true_box_corners", S.camera, S.raised)
read_tvec, t_read = study.exact_readings(S, exact, rng)
t_read

# %%
text, by_loc = study.reading_verdict(read_tvec, t_read)
print(text)
by_loc

# %% [markdown]
# ### 3b. Box corners against true corners
#
# A logo seen obliquely projects to a trapezoid; its axis-aligned box's corners are not the
# projections of any 3D corner. Read correctly (−Rᵀt), no noise: the true projections of the
# same six corners, the six box corners from the segmentation masks, and all twelve true
# corners.

# %%
corner_views = dk.views_from_shots(shots, "corners", S.camera, S.raised)
t_box = study.corner_tables(S, exact, box_views, corner_views, rng)
t_box

# %%
text, box_by_loc = study.box_verdict(S, box_views, t_box, rng)
print(text)
box_by_loc

# %% [markdown]
# ### 3c. Coplanar or raised logo, and which initialisation ITERATIVE uses
#
# OpenCV's ITERATIVE calls points planar when the smallest eigenvalue of their scatter is below
# 1e-3 of the middle one; planar points start from a homography, others from a DLT. Raising one
# logo switches the six points to the DLT, which for nearly coplanar points is ill-conditioned and
# fixes the pose's sign by det(R) of a noise-dominated 3×3 block. Projected points at the six
# locations, detector noise `detector_noise_px`; `iterative_guess` starts at the true pose (the
# best case: tracking from the previous frame).

# %%
t_raise = study.raise_study(S, P, rng)
t_raise.pivot_table(
    index=["raise_cm", "points", "iterative_init"], columns="method", values="flip_rate", sort=False
)

# %%
t_raise.pivot_table(
    index=["raise_cm", "points"], columns="method", values="lateral_rmse_cm", sort=False
)

# %%
raised = study.raise_verdict(t_raise)
print(raised.text)

# %% [markdown]
# ### 3d. Solutions behind the camera and the planar two-fold ambiguity
#
# For coplanar points (z = 0), the pose `R diag(−1, −1, 1), −t` maps every point to minus itself
# in the camera frame, so it reprojects exactly like the truth from behind the camera: OpenCV's
# reprojection cost cannot tell them apart, and only a cheirality check can. A raised logo makes
# the twin's error non-zero but small. The second table is the planar two-fold ambiguity (IPPE's
# two solutions): how often the lower-error solution is the wrong one.

# %%
study.twin_table(S, ["box", "corners"])

# %%
t_ippe = study.ippe_branch_study(S, "corners", list(P.noise_ladder_px), P.study_draws, rng)
t_ippe.pivot_table(index="noise_px", columns="location", values="wrong_branch_rate", sort=False)[
    list(dk.LOCATIONS)
]

# %%
print(study.ippe_verdict(S, t_ippe))

# %% [markdown]
# ### 3e. Pixel noise, target size and distance, against the Cramér–Rao bound
#
# The bound on the docking pose (lateral x, range, yaw) follows from the projection's Jacobian
# for i.i.d. Gaussian pixel noise. Frontal poses, all twelve corners, the recommended estimator.

# %%
t_cond = study.conditioning(S, P, rng)
stage.figure(study.conditioning_figure(t_cond), "conditioning")
t_cond

# %%
text, worst = study.conditioning_verdict(t_cond)
print(text)

# %% [markdown]
# ### 3f. Intrinsics, distortion, autofocus and point ordering
#
# Seed 004 recalibrated and switched off autofocus. The rendered box corners *without* noise (so
# only the systematic effect shows; noise adds the scatter of 3e on top), solved with intrinsics a
# calibration might have handed over; then the boxes in a wrong order (a detector's boxes sorted
# by confidence, not by logo; the two upper logos exchanged).

# %%
t_intr = study.intrinsics_table(S, P, box_views, rng)
t_intr

# %%
t_order = study.order_table(S, box_views, rng)
print(study.intrinsics_verdict(t_intr, t_order))
t_order

# %% [markdown]
# ## 4. Verdict
#
# Which cause produces which symptom, measured above (the numbers in this table are the ones the
# cells computed):

# %%
verdict = study.verdict_table(t_read, t_box, raised, worst)
verdict

# %% [markdown]
# ## 5. Remedies
#
# Each fix added to seed 004's pipeline on the rendered images with detector noise of
# `detector_noise_px`: its lateral RMSE and flip rate.

# %%
remedies = study.remedies(S, P, shots_coplanar, box_views, corner_views, rng)
remedies[study.REMEDY_COLUMNS]

# %% [markdown]
# ## 6. The recommended estimator
#
# `kpwork.pose.solve_pnp_recommended`: SQPnP and EPnP candidates (and both IPPE solutions for
# coplanar points), each refined by Levenberg–Marquardt, any pose with a point behind the camera
# rejected, the least reprojection error kept. Checked by Monte Carlo over random docking poses
# (range `mc_range_min_m`–`mc_range_max_m`, lateral up to `mc_lateral_frac` of the range, yaw
# facing the board ± `mc_yaw_jitter_deg`) with noise uniform in 1–4 px, on seed 004's six box
# corners and on all twelve corners, beside ITERATIVE; then its efficiency at 1 px noise at the
# six locations, and its lateral RMSE at 0.5 m and 1.5 m.

# %%
mc = study.monte_carlo(S, P, rng)
study.table({"Monte Carlo": mc}, ["points", "method"])

# %%
eff, at_range = study.efficiency(S, P, rng)
eff.pivot_table(index="location", columns="method", values="lateral_rmse_over_crlb", sort=False)

# %%
at_range

# %% [markdown]
# ## 7. Seed 004's whole Fig. 2 pattern
#
# Sections 2–4 explain the sign flips and the size of the lateral error, but §4 and Fig. 2
# describe more than that. Each item below is a test on a set of simulated estimates
# (`kpwork.stages.solvepnp_failure.fig2_item_stats`; the clusters are the per-location medians of P3P and EPnP):
#
# | item | statistic | holds when |
# |---|---|---|
# | `abs_x_grows` | Spearman ρ of \|x\| with true \|x\| over the five locations other than `left_far` | ρ ≥ 0.6 |
# | `left_not_mirror` | asymmetry of the (left, right) close and far pairs about their truths' mid-point: 0 mirrored, 1 one side | > 0.5 |
# | `x_negative` | share of P3P / EPnP solves at x < 0 ("all points lie on the negative (right) half plane") | ≥ 0.95 |
# | `range_under` | share of locations whose median range error is negative ("consistently underestimated") | all six |
# | `left_far_near_amcl` | `left_far`–`amcl` distance over the median distance between the six clusters | amcl nearest, < 0.5 |
# | `iterative_flips_most` | ITERATIVE's flip share ("flipped the signs … in almost all estimates") | ≥ 0.8 |
#
# The candidate causes, each a switch on top of section 2's pipeline (raised logo, six box
# corners with `detector_noise_px` of noise, `tvec` read as the position):
#
# * the detector's `fig2_input_px`² input (§3: images resized to 512×512), its boxes in whole
#   pixels of that input and mapped back to 960×720 in one of four ways, exclusive:
#   `resize_per_axis` (960/512 and 720/512: rounding only), `resize_width_factor` (960/512 for
#   both axes: v stretched by 4/3), `resize_height_factor` (720/512 for both axes: u shrunk by 3/4
#   towards the image's left edge), `resize_unmapped` (the 512×512 coordinates used as they are);
# * `base_truth`: the truth noted at the robot's base, `fig2_base_offset_m` behind the camera
#   (§3 relates the camera to the base link; Fig. 2's coordinate systems "give the pose of the
#   robot"); it changes the truth, not the estimates;
# * `heading`: each location's heading off the board centre by up to ±`fig2_heading_max_deg`;
# * `mirrored_model`: the object points measured in a left-handed frame, x right and y down from
#   the upper-left corner as Fig. 1 draws them and the raised logo's offset towards the camera
#   counted positive, so the model is the target's mirror image (§4 stresses that solvePnP works
#   in "the right-hand coordinate system K_logo"); for the raised target the only exact fit of
#   the mirror image is the point-reflected pose, which ITERATIVE's DLT start can reach;
# * `confidence_order`: the boxes handed over in the detector's order of confidence (§4: "sorting
#   by confidence and extracting the top three boxes") against the fixed order of the object
#   points, one order per location (its images of a static scene rank the logos alike).
#
# No coordinate of the six locations is given. Read from §1, §4 and Fig. 2's description, the
# sweep draws each within (lateral x, left negative; range; m): `dock` |x| ≤ 0.05, 0.3–0.6 (the
# target "on the ground in front"); `amcl` |x| ≤ 0.2 (AMCL's 10–20 cm arrival error), 1.0–2.0 (where
# vision takes over); `left_close` −0.4 to −0.1, 0.5–1.0; `left_far` −0.7 to −0.2, 1.0–2.0; the
# right ones mirrored, drawn independently; a far location farther from the board centre than its
# side's close one, and every box inside the image. The first draw is the notebook's own
# (`loc_lateral_m`, `loc_range_m`). All 80 sets of causes see the same poses and detector noise
# within a draw; an item counts as reproduced by a set when it holds in at least `fig2_min_rate`
# of the `fig2_sweep_draws` draws.

# %%
rng_fig2 = np.random.default_rng([P.seed, 7])  # its own draws: sections 1-6 are unchanged
first = (list(P.loc_lateral_m), list(P.loc_range_m))
sweep = study.fig2_sweep(
    S,
    P.fig2_sweep_draws,
    P.fig2_sweep_images,
    P.detector_noise_px,
    P.jitter_m,
    P.jitter_deg,
    P.fig2_base_offset_m,
    P.fig2_heading_max_deg,
    rng_fig2,
    first=first,
    input_px=P.fig2_input_px,
)
fig2_rates, fig2_best = study.fig2_verdict(sweep, P.fig2_min_rate)
fig2_rates

# %% [markdown]
# The statistics at the notebook's own coordinates (draw 0), every set of causes:

# %%
sweep[sweep.draw == 0].set_index("causes")[
    list(study.FIG2_ITEMS) + ["range_err_mean_m", "y_abs_median_m", "left_far_nearest_is_amcl"]
]

# %%
print(study.fig2_sentence(fig2_rates, fig2_best, P.fig2_min_rate))

# %% [markdown]
# ### Conclusions on the whole pattern
#
# In the default profile (60 draws of the locations, 3 images per location and draw; rates are
# shares of the draws; the full table is in `docs/findings/solvepnp.md`):
#
# * **`x_negative` and `left_not_mirror` follow from reading `tvec` alone.** With the camera facing
#   the board, `tvec`'s x is the board's upper-left corner seen from the camera, about −w/2 at every
#   location, so every cluster sits at x < 0 and the left ones cannot mirror the right ones. Heading
#   offsets of ±10° move x by about the range times the offset and break `x_negative`; so do boxes
#   handed over in confidence order (a wrong logo for a correspondence throws the pose far off).
# * **`range_under` needs the truth noted at the base or boxes mapped back with the width's factor**
#   (y stretched by 4/3: the board looks taller, so nearer). Without either, `tvec`'s z, the depth
#   of the board's corner, is longer than the perpendicular range at oblique views and the distance
#   is overestimated by a few cm; the height's factor and unmapped boxes overestimate it more.
# * **`abs_x_grows` stays unexplained.** Facing the board, `tvec`'s |x| = (w/2)·cos of the viewing
#   angle shrinks as |x_true| grows. Boxes mapped back with the height's factor (u shrunk by 3/4
#   towards the image's left edge) or left in 512×512 pixels reverse the trend: they move every
#   point towards the left edge by an angle, so x ≈ −(angle × range) and |x| grows with the *range*.
#   That follows |x_true| only where the far locations are also the lateral ones, in at most about
#   45 % of the placements (`amcl`, far and nearly central, breaks it), and both overestimate the
#   distance, so no set holds it together with `range_under` in most placements.
# * **`left_far_near_amcl` stays unexplained.** The clusters differ mainly in range, and `left_far`
#   lands next to `amcl` when their ranges happen to be close, in about a quarter to a third of the
#   draws whatever the causes: it depends on where the locations were.
# * **`iterative_flips_most` stays unexplained.** The mirrored model (the target measured in a
#   left-handed frame) is the one cause that makes ITERATIVE flip by construction: with exact
#   corner projections its only exact fit is the point-reflected pose, and ITERATIVE lands on it at
#   every location (a unit test). But the raised logo's signature in the image is under a pixel at
#   a metre, frontally, and 2 px of detector noise and the boxes' own corner errors drown it: in the
#   sweep ITERATIVE flips about half of its estimates under every set, mirrored or not, and 80 % or
#   more in at most a few per cent of the draws.
#
# The smallest set of causes that reproduces the most items is a single cause,
# **`resize_width_factor`**, with 3 of the 6 items (`left_not_mirror`, `x_negative`,
# `range_under`); `base_truth` reproduces the same three and, unlike the width's factor (median
# cluster |y| 9.5 cm), keeps y at the 2 cm seed 004 found accurate. No set of two to five causes
# adds an item. That is two short of the bar of 5: `abs_x_grows`, `left_far_near_amcl` and
# `iterative_flips_most` are reproduced by none of the candidate causes the seed text supports
# (the 512×512 input mapped back in four ways, the truth at the base, heading offsets, a mirrored
# model, the confidence order), alone or combined, in most of the sweep's placements. The verdict
# printed above is recomputed on every run; `docs/findings/solvepnp.md` keeps the table.

# %% [markdown]
# ## Metrics
#
# Targets and paper anchors: `src/kpwork/assets/anchors.yaml`.

# %%
metrics = study.stage_metrics(
    repro,
    t_read,
    t_box,
    raised,
    mc,
    eff,
    at_range,
    remedies,
    fig2_rates,
    fig2_best,
    P.fig2_min_rate,
)
doc = stage.finish(metrics)
report.comparison_table(doc)
