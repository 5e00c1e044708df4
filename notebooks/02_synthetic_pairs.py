# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 02 · Synthetic paired images: the robot with markers and, for the same configuration, without
#
# Seed 000 glues ArUco markers on a Franka Panda, takes the marker centres as keypoint labels and
# inpaints the markers away before training a detector; it could only photograph the robot with
# markers and *another* time without. In simulation both images of a pair show the same
# configuration under the same light, so the clean image is exact ground truth for the
# inpainting stage and the markerless test set for the detector. Seed 002 needs the same kind of
# data for an excavator arm, with true joint angles for pose recovery.
#
# For every sampled configuration pybullet renders, through the camera calibrated in stage 01
# (its lens distortion applied, 640×480):
#
# * **a.** the robot with its markers (textured quads glued a few millimetres off the links), and
# * **b.** the identical scene with the quads moved out of view.
#
# Labels come from detecting the markers with `cv2.aruco.ArucoDetector` (DICT_4X4_50) on image
# (a), as a user would on a photograph; the keypoint is the marker's projective centre, the
# intersection of the diagonals of the detected corners (undistorted with the *calibrated*
# camera first, then distorted back). A marker that is not found gets visibility 0 and no
# position.
#
# Seed 000's inpainter learns from *separate* marker-free photos; no real rig has a clean
# image at each labelled pose. So besides the pairs there is an **`unpaired`** split:
# marker-free renders at configurations drawn on their own random stream and redrawn when
# within `unpaired_min_dist_rad` (largest joint difference) of any configuration of a labelled
# split. It holds images only: no labels, corners, joint angles or masks, in its files or its
# manifest entries. And since a detector that works only on a grey background proves little,
# **clutter** (a params switch) gives every image a random procedural backdrop and floor and a
# few pybullet_data objects, a random light, sensor noise and a slight defocus; the
# **`test_plain`** split renders the test configurations again on the plain background (the test
# images' light, no noise, no defocus), so detectors are scored on both.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/02_synthetic_pairs.yaml)
seed = 0
camera_dir = "data/calibration/default"
out_root = "data/synthetic/default"
robots = ["panda", "excavator"]
workers = 2
overwrite = False
panda_n_train = 1600
panda_n_val = 200
panda_n_test = 200
panda_n_eval = 20
panda_n_trajectory = 150
panda_n_unpaired = 800
excavator_n_train = 1000
excavator_n_val = 100
excavator_n_test = 100
excavator_n_eval = 20
excavator_n_trajectory = 150
excavator_n_unpaired = 500
trajectory_waypoints = 6
unpaired_min_dist_rad = 0.05
label_supersample = 3
mask_scale = 1.5
mask_grow_px = 3
bb_size_px = 40.0
image_noise_std = 2.0
randomize_light = True
randomize_background = False
background_rgb = [96, 104, 112]
clutter = True
blur_sigma_px = 0.6
min_side_px = 15.0
max_normal_deg = 60.0
n_show = 6
bench_pairs = 240

# %%
import pandas as pd

from kpwork import datasets as ds
from kpwork import params, report
from kpwork.stages import synthetic_pairs as st

STEM = "02_synthetic_pairs"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
stage = report.Stage(STEM, P)
cam_true, cam_cal, specs = st.setup(P)
print(stage.describe())

# %% [markdown]
# ## The robots and their markers
#
# The Panda moves in a vertical plane as in seed 000 (joints 2, 4 and 6, whose axes are parallel;
# the others held); the camera faces that plane. The excavator is our URDF of seed 002's
# Appendix A at 1:10 (swing, boom, stick, bucket), turned 0.45 rad towards the camera so that swinging
# moves its keypoints across the image rather than only along the line of sight. Marker
# placements are data (`src/kpwork/assets/markers.yaml`); each marker is turned 20° in its plane,
# because a marker whose edges stay parallel to the image axes has aliased edges whose error
# does not average out.

# %%
st.marker_placements(specs)

# %% [markdown]
# ## Generate
#
# Each dataset is rendered by worker processes (one pybullet client each) into a hidden
# `.partial` folder, one record per finished image, so an interrupted run resumes where it
# stopped; the folder is renamed into place when complete. A folder that already holds this
# dataset with the same params is reused; one made with other params is an error unless
# `overwrite` is set. Splits: train / val / test (random configurations), `eval` (seed 000's 20
# configurations spread over the workspace, by farthest-point sampling of keypoint positions), and
# `trajectory` (one continuous motion through random waypoints, for seed 000 Fig. 6 and later for
# control).

# %%
gens, mans = st.generate_all(P, specs, cam_true, cam_cal)
df = ds.marker_tables({r: st.labelled(m) for r, m in mans.items()})
st.split_sizes(mans)

# %% [markdown]
# ## Pairs with labels, masks and boxes
#
# Left: the marker image with the detected centre (green), the seed-000 box of `bb_size_px`
# around it (red) and the true projection of the 3D marker centre (blue cross). Middle: the
# inpainting mask, the detected marker polygon scaled by `mask_scale` about its centre. Right: the
# clean image of the same configuration.

# %%
for r in specs:
    imgs, titles = st.pair_panels(gens[r].path, mans[r], r, P.n_show)
    stage.figure(report.image_grid(imgs, titles, cols=3, width_in=13), f"pairs_{r}")

# %% [markdown]
# ## Clutter, the plain test split and the unpaired images
#
# Clutter is placed where it cannot hide the robot: the backdrop and every object lie wholly
# beyond the robot's farthest point along the camera axis (boxes holding its visual meshes,
# plus 3 cm), the floor is below its lowest point with the camera above it
# (`kpwork.render.clutter`). Both images of a pair get the same clutter, light, noise draw and
# defocus, so they differ only around the markers; the inpainting mask is the detected marker
# grown by `mask_scale` and `mask_grow_px` (the defocus spreads a marker by up to
# `ceil(2 blur_sigma_px)` pixels). The plain test split shows the test configurations on the
# uniform background; the unpaired images are what an inpainter may learn the robot from.

# %%
for r in specs:
    imgs, titles = st.image_panels(gens[r].path, mans[r], "test_plain", P.n_show // 2, "markers")
    imgs2, titles2 = st.image_panels(gens[r].path, mans[r], "unpaired", P.n_show)
    if imgs or imgs2:
        stage.figure(
            report.image_grid(imgs + imgs2, titles + titles2, cols=3, width_in=13),
            f"plain_and_unpaired_{r}",
        )
diff = {r: st.pair_diff_outside_mask(gens[r].path, mans[r]) for r in specs}
pd.DataFrame(diff, index=["max diff outside mask", "pairs with an unmasked marker", "pairs"]).T

# %% [markdown]
# ## How good are the labels?
#
# The label error is the distance between the detected centre and the true projection of the 3D
# marker centre through the true camera. Each marker found on the 1× image is re-detected on a
# window of the same scene rendered at `label_supersample`× and averaged down: a real camera
# integrates light over each pixel, while the renderer samples one point per pixel, and the
# aliased edges of a 1× render bias the corners (the 1× error is shown for comparison). The
# third panel is how far the mean of the four corners lies from the projective centre: the
# mean is the wrong centre under perspective.

# %%
stage.figure(st.label_error_figure(df), "label_error")
st.summary_table(df)

# %% [markdown]
# ## Which markers are found
#
# `marker_detect_rate` counts markers whose black square is fully visible (not occluded by
# another link), projected at least `min_side_px` per side, with a normal within
# `max_normal_deg` of the camera axis; `marker_detect_rate_all` counts every marker.

# %%
stage.figure(st.detection_figure(df, P.min_side_px, P.max_normal_deg), "detection")
df.groupby("robot")[["eligible", "detected"]].mean().round(4)

# %% [markdown]
# ## Workspace coverage
#
# Where the keypoints of the training set fall in the image, the spread-out evaluation
# configurations, and the continuous trajectory.

# %%
stage.figure(st.coverage_figure(mans, cam_true.width, cam_true.height), "coverage")

# %% [markdown]
# ## Speed
#
# Measured on a fresh benchmark dataset of `bench_pairs` pairs per robot, generated into a
# temporary folder and deleted, so the figure does not depend on whether the datasets above were
# reused. `pairs_per_s` includes everything: worker start-up, both renders, detection, the
# supersampled label windows, labels and writing; `render_only_per_s` is the same run's pybullet
# time alone (summed over pairs, divided by the number of workers).

# %%
timings = st.benchmarks(P, specs, cam_true, cam_cal)
pd.DataFrame(timings).T

# %% [markdown]
# ## Integrity and metrics
#
# Every file's checksum is in the manifest; `verify` re-reads them all.

# %%
st.check_integrity(gens)
metrics = st.generation_metrics(timings, mans)
metrics["pair_max_diff_outside_mask"] = max(d[0] for d in diff.values())
metrics["pairs_with_unmasked_marker_frac"] = float(
    sum(d[1] * d[2] for d in diff.values()) / max(sum(d[2] for d in diff.values()), 1)
)
doc = stage.finish(metrics)
report.comparison_table(doc)

# %% [markdown]
# ## Conclusions
#
# * Labels: the detected centres lie about 0.1 px from the true projections on average with
#   the supersampled windows (about twice that on the 1× image), on cluttered, noisy and
#   slightly defocused images as on plain ones.
# * A pair differs only inside its inpainting mask (`pair_max_diff_outside_mask` = 0) except
#   where a marker on the image was not detected and so has no mask
#   (`pairs_with_unmasked_marker_frac`): a user would not know it is there either.
# * The `unpaired` split holds images only; its nearest configuration to a labelled one is
#   `unpaired_min_config_dist_rad` away (above `unpaired_min_dist_rad` by construction). It is
#   what a fair inpainter may learn from; the paired clean renders remain an oracle.
# * Clutter costs time: per pair on one worker about 1.5× (Panda) and 1.8× (excavator) of the
#   plain scene (docs/findings/clutter-and-unpaired.md); `pair_time_s_clutter` is this run's.
