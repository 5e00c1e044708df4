# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 · Camera calibration
#
# Every later stage renders and measures through one camera model, so this stage establishes it
# with exact ground truth, which the seeds could not have:
#
# * **a. Mono calibration** (seed 001 §3.1, seed 002 §4.1.1.1): a ChArUco board and a
#   checkerboard rendered by pybullet at random poses through a RealSense-like camera (seed 002
#   eq. 4.7 gives K at 1280×720; we halve the focal lengths and the principal point's offset for
#   640×480), with a known lens distortion; corners detected with OpenCV; `cv2.calibrateCamera`.
# * **b. Stereo** (seed 001): a second camera at a known baseline; `cv2.stereoCalibrate`;
#   triangulation error against pixel noise with OpenCV and pycolmap.
# * **c. Camera-to-robot-base extrinsics** (seed 002 §4.1.2, `g_cw`): boards at known poses in
#   the robot base frame give `T_cam_base` by PnP.
#
# The calibrated camera is saved to `camera.json` for the next stages.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/01_camera_calibration.yaml)
seed = 0
out_dir = 'data/calibration/default'
image_width_px = 640
image_height_px = 480
fx_px = 459.3343
fy_px = 459.2091
cx_px = 319.4449
cy_px = 240.2575
k1 = -0.06
k2 = 0.08
p1 = 0.0008
p2 = -0.0005
k3 = 0.0
supersample = 3
image_noise_std = 2.0
fix_k3 = True
charuco_squares_x = 12
charuco_squares_y = 9
charuco_square_m = 0.025
charuco_marker_m = 0.015
checker_cols = 9
checker_rows = 6
checker_square_m = 0.03
n_views = 40
min_views = 6
view_distance_min_m = 0.3
view_distance_max_m = 0.5
max_tilt_deg = 50.0
views_ladder = '6, 10, 15, 20, 30, 40'
noise_ladder_px = '0, 0.1, 0.25, 0.5, 1.0'
study_repeats = 4
stereo_baseline_m = 0.12
stereo_toe_in_deg = 4.0
stereo_focal_scale = 1.01
stereo_n_views = 25
stereo_distance_min_m = 0.35
stereo_distance_max_m = 0.6
triang_n_points = 400
triang_depth_min_m = 0.5
triang_depth_max_m = 1.5
triang_noise_ladder_px = '0, 0.5, 1, 2, 3, 5'
cam_eye_x_m = 0.0
cam_eye_y_m = -1.3
cam_eye_z_m = 0.5
cam_target_x_m = 0.0
cam_target_y_m = 0.0
cam_target_z_m = 0.45
ext_n_placements = 6
ext_squares_x = 8
ext_squares_y = 6
ext_square_m = 0.05
ext_marker_m = 0.03
ext_distance_min_m = 0.7
ext_distance_max_m = 1.3
photo_n_views = 40
photo_blur_sigma_px = 0.8
photo_vignette = 0.35
photo_noise_dn = 3.0
photo_jpeg_quality = 75
photo_detector = "classic"
images_dir = ""
photo_board = "checkerboard:9x6:0.025"

# %%
import matplotlib.pyplot as plt
import numpy as np

from kpwork import calibration as cal
from kpwork import geometry as geo
from kpwork import params, report
from kpwork import photo_calibration as pcal
from kpwork import photo_fidelity as pfid
from kpwork.fileio import atomic_dir, resolve

STEM = "01_camera_calibration"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
cal.check_stage_params(P)
stage = report.Stage(STEM, P)
rng = np.random.default_rng(P.seed)
print(stage.describe())

# %% [markdown]
# ## a. Mono calibration
#
# The ground-truth camera and the two boards. Views are drawn at random distances and tilts with
# the whole board inside the image; each is rendered with the lens distortion applied (pinhole
# render of a wider field, supersampled, resampled through the distortion model).

# %%
true = cal.true_camera(P)
charuco = cal.CharucoBoard(P.charuco_squares_x, P.charuco_squares_y, P.charuco_square_m, P.charuco_marker_m)
checker = cal.Checkerboard(P.checker_cols, P.checker_rows, P.checker_square_m)
distances = (P.view_distance_min_m, P.view_distance_max_m)
poses = cal.sample_board_poses(charuco, true, P.n_views, rng, distances, P.max_tilt_deg)
views = cal.render_board_views(charuco, [true], poses, P.supersample, P.image_noise_std, rng)[0]
det = cal.detect_views(charuco, views)
mono = cal.calibrate_mono(charuco, det, (true.width, true.height), P.min_views, P.fix_k3, name="cam0")
print(f"ChArUco: board found in {len(det)} of {len(views)} views; skipped: {det.skipped or 'none'}")

# %%
shown = [v for v in views if v.name in det.names][:8]
fig = report.image_grid([v.rgb for v in shown], [v.name for v in shown],
                        [det.uv[det.names.index(v.name)] for v in shown])
stage.figure(fig, "charuco_views")

# %%
poses_cb = cal.sample_board_poses(checker, true, P.n_views, rng, distances, P.max_tilt_deg)
views_cb = cal.render_board_views(checker, [true], poses_cb, P.supersample, P.image_noise_std, rng)[0]
det_cb = cal.detect_views(checker, views_cb)
mono_cb = cal.calibrate_mono(checker, det_cb, (true.width, true.height), P.min_views, P.fix_k3, name="cam0")
print(f"checkerboard: board found in {len(det_cb)} of {len(views_cb)} views; skipped: {det_cb.skipped or 'none'}")

# %% [markdown]
# ### Photo-like views: the checkerboard detectors a real camera's photos would meet
#
# The same board rendered through the same camera in `photo_n_views` new poses (a generator of
# its own, so no later draw moves), each degraded as a photograph is (defocus blur
# `photo_blur_sigma_px`, vignetting, sensor noise, JPEG, greyscale: `kpwork.photo_fidelity`),
# then calibrated with each corner detector: OpenCV's classic pipeline (`findChessboardCorners`
# and `cornerSubPix`, its window fitted to the corner spacing), the same with OpenCV's fixed
# 11 px window, `findChessboardCornersSB`, and OpenCV's tutorial as written.
# `fx_rel_diff_vs_opencv` compares kpwork's calibration with plain `cv2.calibrateCamera` on the
# same corners. With `images_dir` set, the user's own photos of `photo_board` are calibrated
# the same way (`kpwork.photo_calibration`, also `kpwork calibrate` on the command line).

# %%
deg = pfid.Degradation(P.photo_blur_sigma_px, P.photo_vignette, P.photo_noise_dn, P.photo_jpeg_quality, gray=True)
photo_m = pfid.photo_fidelity(true, checker, P.photo_n_views, np.random.default_rng([P.seed, 36]), deg,
                              default=P.photo_detector, fix_k3=P.fix_k3, distance_m=distances,
                              max_tilt_deg=P.max_tilt_deg, supersample=P.supersample)
pfid.fidelity_table(photo_m).round(6)

# %%
if P.images_dir:
    how, win = pfid.VARIANTS[P.photo_detector]
    photo = pcal.calibrate_photos(P.images_dir, P.photo_board, how, fix_k3=P.fix_k3, min_views=P.min_views, subpix_win=win)
    photo.camera.save(resolve(P.out_dir) / "photo_camera.json")
    print(f"{P.images_dir}: board in {len(photo.used)} views, none in {photo.skipped or 'none'}; RMS {photo.rms_px:.3f} px")
    print(photo.camera.K)

# %% [markdown]
# Recovered against true intrinsics. `lens_max_disp_px` is the largest distance between where
# the true and the recovered lens put the same ray anywhere in the image: distortion terms are
# correlated, so this says more than the terms one by one.

# %%
cal.intrinsics_table({"ChArUco": mono, "checkerboard": mono_cb}, true)

# %% [markdown]
# ### Intrinsic error against the number of views and against corner noise
#
# Random subsets of the ChArUco views, and extra Gaussian noise added to the detected corners
# (seed 001 asks for at least `2·N·K ≥ 6K + 4` corner observations; the error keeps falling far
# beyond that minimum).

# %%
df_views = cal.views_study(charuco, det, true, params.parse_list(P.views_ladder, int), P.study_repeats, rng, P.fix_k3)
df_noise = cal.noise_study(charuco, det, true, params.parse_list(P.noise_ladder_px), P.study_repeats, rng, P.fix_k3)
fig, axes = plt.subplots(1, 2, figsize=(12, 4))
report.line_plot(df_views, "n_views", ["fx_rel_err", "fy_rel_err", "cx_rel_err", "cy_rel_err"], "views", "relative error", "against the number of views", logy=True, ax=axes[0])
report.line_plot(df_noise, "noise_px", ["fx_rel_err", "fy_rel_err", "cx_rel_err", "cy_rel_err"], "added corner noise (px)", "relative error", "against corner noise", logy=True, ax=axes[1])
stage.figure(fig, "intrinsics_studies")
df_views.groupby("n_views").mean(numeric_only=True)

# %% [markdown]
# ## b. Stereo calibration and triangulation
#
# Camera 1 sits `stereo_baseline_m` to the right of camera 0, toed in, with its own focal length.
# Each camera is calibrated alone (camera 0 by section a), then `cv2.stereoCalibrate` with both
# intrinsics fixed recovers the relative pose from views that both cameras see. Triangulation
# uses the *estimated* calibration on points projected by the *true* cameras.

# %%
cam1_true = cal.stereo_rig(true, P.stereo_baseline_m, P.stereo_toe_in_deg, P.stereo_focal_scale)
stereo_distances = (P.stereo_distance_min_m, P.stereo_distance_max_m)
poses_st = cal.sample_board_poses(charuco, [true, cam1_true], P.stereo_n_views, rng, stereo_distances, P.max_tilt_deg)
views0, views1 = cal.render_board_views(charuco, [true, cam1_true], poses_st, P.supersample, P.image_noise_std, rng)
det0, det1 = cal.detect_views(charuco, views0), cal.detect_views(charuco, views1)
mono1 = cal.calibrate_mono(charuco, det1, (true.width, true.height), P.min_views, P.fix_k3, name="cam1")
stereo = cal.calibrate_stereo(charuco, det0, det1, mono.camera, mono1.camera, P.min_views)
T_cam1_cam0_true = cam1_true.T_cam_world @ true.T_world_cam
stereo_err = cal.stereo_errors(stereo.T_cam1_cam0, T_cam1_cam0_true)
stereo_err

# %%
est0 = mono.camera
est1 = mono1.camera.copy(T_cam_world=stereo.T_cam1_cam0)
df_tri = cal.triangulation_study(true, cam1_true, est0, est1, P.triang_n_points, (P.triang_depth_min_m, P.triang_depth_max_m), params.parse_list(P.triang_noise_ladder_px), rng)
ax = report.line_plot(df_tri, "noise_px", ["mean_mm_cv2", "mean_mm_colmap"], "pixel noise (px)", "mean 3D error (mm)", "cv2.triangulatePoints vs pycolmap.triangulate_point")
stage.figure(ax.figure, "triangulation")
df_tri

# %% [markdown]
# ## c. Camera-to-robot-base extrinsics (`T_cam_base`, the seeds' `g_cw`)
#
# The camera is placed where the later stages need it (looking at the robot from the front).
# A larger ChArUco board is put at `ext_n_placements` known poses in the robot base frame, as the
# thesis did with its Vicon-tracked checkerboard; all corners of all placements, mapped into the
# base frame, form one PnP problem solved with the *calibrated* intrinsics.

# %%
T_base_cam = geo.look_at([P.cam_eye_x_m, P.cam_eye_y_m, P.cam_eye_z_m], [P.cam_target_x_m, P.cam_target_y_m, P.cam_target_z_m])
cam_base_true = true.copy(T_cam_world=geo.inverse(T_base_cam))
ext_board = cal.CharucoBoard(P.ext_squares_x, P.ext_squares_y, P.ext_square_m, P.ext_marker_m)
poses_ext = cal.sample_board_poses(ext_board, cam_base_true, P.ext_n_placements, rng, (P.ext_distance_min_m, P.ext_distance_max_m), P.max_tilt_deg)
views_ext = cal.render_board_views(ext_board, [cam_base_true], poses_ext, P.supersample, P.image_noise_std, rng)[0]
T_base_boards = {v.name: T_base_cam @ v.T_cam_board for v in views_ext}
det_ext = cal.detect_views(ext_board, views_ext)
T_cam_base, ext_rms_px = cal.camera_to_base(ext_board, det_ext, T_base_boards, mono.camera)
ext_err = cal.extrinsic_errors(T_cam_base, cam_base_true.T_cam_world)
print(f"board found in {len(det_ext)} of {len(views_ext)} placements; PnP RMS {ext_rms_px:.3f} px")
ext_err

# %% [markdown]
# ## Save the calibrated cameras
#
# `camera.json` is the calibrated camera 0 with its estimated `T_cam_world = T_cam_base`: what
# the next stages render and measure through. `camera_true.json` is the ground truth (for
# analysis only), `stereo.json` the calibrated pair.

# %%
with atomic_dir(resolve(P.out_dir)) as tmp:
    mono.camera.copy(T_cam_world=T_cam_base).save(tmp / "camera.json")
    cam_base_true.save(tmp / "camera_true.json")
    cal.save_stereo(tmp / "stereo.json", est0, est1)
print("wrote", resolve(P.out_dir))

# %% [markdown]
# ## Metrics
#
# Headline intrinsics come from the ChArUco calibration; the checkerboard's are listed with the
# suffix `_checkerboard`. Targets and paper anchors: `src/kpwork/assets/anchors.yaml`.

# %%
metrics = {
    **cal.mono_metrics(mono, true),
    **cal.mono_metrics(mono_cb, true, suffix="_checkerboard"),
    **stereo_err,
    **cal.triangulation_metrics(df_tri),
    **ext_err,
    "extrinsic_rms_px": ext_rms_px,
    **{k: v for k, v in photo_m.items() if k.startswith(("photo_fx_rel_err", "photo_detect_rate")) or k == "fx_rel_diff_vs_opencv"},
}
doc = stage.finish(metrics)
report.comparison_table(doc)
