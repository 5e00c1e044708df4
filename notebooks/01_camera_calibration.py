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
out_dir = "data/calibration/default"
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
views_ladder = [6, 10, 15, 20, 30, 40]
noise_ladder_px = [0, 0.1, 0.25, 0.5, 1.0]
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
triang_noise_ladder_px = [0, 0.5, 1, 2, 3, 5]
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
import numpy as np

from kpwork import params, report
from kpwork import photo_fidelity as pfid
from kpwork.stages import camera_calibration as st

STEM = "01_camera_calibration"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
st.check_stage_params(P)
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
true = st.true_camera(P)
charuco, checker = st.boards(P)
mono = st.calibrate_board(charuco, true, P, rng)
print(mono.summary("ChArUco"))

# %%
stage.figure(st.views_figure(mono), "charuco_views")

# %%
mono_cb = st.calibrate_board(checker, true, P, rng)
print(mono_cb.summary("checkerboard"))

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
photo_m = st.photo_study(P, true, checker)
pfid.fidelity_table(photo_m).round(6)

# %%
photo = st.calibrate_user_photos(P)
photo.camera.K if photo else None

# %% [markdown]
# Recovered against true intrinsics. `lens_max_disp_px` is the largest distance between where
# the true and the recovered lens put the same ray anywhere in the image: distortion terms are
# correlated, so this says more than the terms one by one.

# %%
st.intrinsics_table({"ChArUco": mono.result, "checkerboard": mono_cb.result}, true)

# %% [markdown]
# ### Intrinsic error against the number of views and against corner noise
#
# Random subsets of the ChArUco views, and extra Gaussian noise added to the detected corners
# (seed 001 asks for at least `2·N·K ≥ 6K + 4` corner observations; the error keeps falling far
# beyond that minimum).

# %%
df_views, df_noise, fig = st.intrinsic_studies(P, mono, true, rng)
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
stereo = st.stereo_section(P, charuco, true, mono.result.camera, rng)
stereo.errors

# %%
df_tri, fig = st.triangulation(P, true, stereo, rng)
stage.figure(fig, "triangulation")
df_tri

# %% [markdown]
# ## c. Camera-to-robot-base extrinsics (`T_cam_base`, the seeds' `g_cw`)
#
# The camera is placed where the later stages need it (looking at the robot from the front).
# A larger ChArUco board is put at `ext_n_placements` known poses in the robot base frame, as the
# thesis did with its Vicon-tracked checkerboard; all corners of all placements, mapped into the
# base frame, form one PnP problem solved with the *calibrated* intrinsics.

# %%
ext = st.extrinsics(P, true, mono.result.camera, rng)
print(ext.summary())
ext.errors

# %% [markdown]
# ## Save the calibrated cameras
#
# `camera.json` is the calibrated camera 0 with its estimated `T_cam_world = T_cam_base`: what
# the next stages render and measure through. `camera_true.json` is the ground truth (for
# analysis only), `stereo.json` the calibrated pair.

# %%
print("wrote", st.save_cameras(P.out_dir, mono.result.camera, ext, stereo))

# %% [markdown]
# ## Metrics
#
# Headline intrinsics come from the ChArUco calibration; the checkerboard's are listed with the
# suffix `_checkerboard`. Targets and paper anchors: `src/kpwork/assets/anchors.yaml`.

# %%
metrics = st.stage_metrics(mono.result, mono_cb.result, true, stereo, df_tri, ext, photo_m)
doc = stage.finish(metrics)
report.comparison_table(doc)
