# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 05 · Pose recovery: joint angles from 2D keypoints
#
# Seed 002 (VECTOR) recovers the joint angles of an encoder-less scale excavator from one RGB
# image: four 2D keypoints, a calibrated camera and the arm's geometry, solved by
# Levenberg–Marquardt over product-of-exponentials (POE) forward kinematics (§4.3, eqs.
# 4.12–4.23). It reports 3.28° mean joint error (CRAVES 4.18°, RoboPose 5.4°; Table 4.6), a
# latency of ≈1.33 s in the joint computation that made its controller oscillate (§5.5.1;
# estimates at 5 Hz, the rate of eq. 5.2's filter), and a 0.7 Hz Butterworth filter that
# smooths but delays (eq. 5.2).
#
# Here the truth is exact, so we can ask how good the solver is, not only how large its error:
#
# * **a.** the POE chain of our URDF robots, checked against pybullet and finite differences;
# * **b.** where to put the camera, from the Cramér–Rao bound (CRLB) of the joint angles;
# * **c.** accuracy against pixel noise (0–5 px) per joint, excavator and planar Panda, against
#   the CRLB;
# * **d.** the alternatives the thesis discusses (3D distance, OKS-weighted) and robust losses;
# * **e.** where it breaks: hidden keypoints, cold starts, the calibrated camera;
# * **f.** keypoints found in rendered images (ArUco centres, the trained detector when it exists);
# * **g.** trajectories with one to four joints moving (Tables 4.2–4.5), filtered and not, and
#   as the estimates arrive 1.33 s late;
# * **h.** solve time per frame.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/05_pose_recovery.yaml)
seed = 0
calibration_dir = "data/calibration/default"
fk_configs = 200
jacobian_configs = 50
n_configs = 150
margin_px = 10.0
noise_ladder_px = [0, 0.5, 1, 2, 3, 4, 5]
compare_noise_px = 1.0
init_perturb_deg = 5.0
oks_k_px = 5.0
huber_px = 2.0
cold_fail_deg = 10.0
occlusion_configs = 60
excavator_base_yaw_rad = -0.45
placement_yaws_rad = [0.0, -0.225, -0.45, -0.675, -0.9]
placement_configs = 60
traj_frames = 400
traj_fs_hz = 5.0
traj_segment_s = 3.0
traj_hold_s = 1.0
traj_noise_px = 1.0
traj_latency_s = 1.33
filter_order = 2
filter_cutoff_hz = 0.7
dataset_dir = "data/synthetic/default/excavator"
dataset_split = "test"
detector_path = "data/models/default/detector_excavator_learned.pt"
detector_image_kind = "clean"
detector_min_score = 0.5
detector_passes = "no_wide"
max_images = 200

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from kpwork import filters, params, report, robots
from kpwork import kinematics as kin
from kpwork.camera import Camera
from kpwork.fileio import resolve
from kpwork.stages import pose_recovery as rc

STEM = "05_pose_recovery"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
rc.check_stage_params(P)
stage = report.Stage(STEM, P)
rng = np.random.default_rng(P.seed)
cam_true = Camera.load(resolve(P.calibration_dir) / "camera_true.json")
cam_cal = Camera.load(resolve(P.calibration_dir) / "camera.json")
ladder = list(P.noise_ladder_px)
specs = {
    "excavator": robots.load_spec("excavator", base_rpy=[0.0, 0.0, P.excavator_base_yaw_rad]),
    "panda": robots.load_spec("panda"),
}
chains = {k: kin.chain_from_spec(s) for k, s in specs.items()}
# the truth projects through the true camera; the solver sees the true one (estimator alone)
# or the calibrated one (the deployed pipeline); T_cam_base = T_cam_world @ T_world_base
m_true = {
    k: kin.ProjectionModel(cam_true, cam_true.T_cam_world @ s.T_world_base, chains[k])
    for k, s in specs.items()
}
m_cal = {
    k: kin.ProjectionModel(cam_cal, cam_cal.T_cam_world @ s.T_world_base, chains[k])
    for k, s in specs.items()
}
print(stage.describe())

# %% [markdown]
# ## a. The POE chain (seed 002 eqs. 4.12–4.23, §4.4.2)
#
# Screw axes `Slist` of the active joints in the base frame at home (all active joints at 0),
# and the home pose `M` of every keypoint frame. The keypoints are marker centres, a fixed offset
# from their link's joint (the thesis's "extra transformation from the joint center to the
# detected keypoint", §4.3.3.2), so no joint-centre assumption enters. Forward kinematics is
# checked against pybullet's `getLinkState` over random configurations, the analytic Jacobians
# (keypoint positions and their projections) against central differences.

# %%
pd.DataFrame(
    [
        {
            "robot": k,
            "joint": j,
            **dict(
                zip(["wx", "wy", "wz", "vx", "vy", "vz"], np.round(c.Slist[:, i], 4), strict=True)
            ),
        }
        for k, c in chains.items()
        for i, j in enumerate(c.joint_names)
    ]
)

# %%
checks = {}
for k, s in specs.items():
    fk_err = rc.fk_check(s, chains[k], s.sample_q(rng, P.fk_configs))
    jac_err = rc.jacobian_check(m_true[k], s.sample_q(rng, P.jacobian_configs))
    checks[k] = {**fk_err, "jacobian_max_rel_err": jac_err}
pd.DataFrame(checks).T

# %% [markdown]
# ## b. Camera placement from the Cramér–Rao bound
#
# For independent Gaussian pixel noise σ the Fisher information of the joint angles is
# `JᵀJ/σ²`, with `J` the reprojection Jacobian; its inverse bounds the covariance of any
# unbiased estimate. The camera is fixed by stage 01 (it looks at the Panda's base from the
# front); the excavator sits beside it, and its base yaw decides how the arm's motions are seen.
# Facing the camera squarely (yaw 0 in the world) the boom/stick/bucket plane is almost
# perpendicular to the optical axis: those joints are well seen, but swing moves the keypoints
# mostly along the line of sight. The table gives the bound per joint at 1 px for several yaws.

# %%
yaws = list(P.placement_yaws_rad)
df_place = rc.placement_study(
    "excavator", yaws, cam_true, cam_true.T_cam_world, P.placement_configs, rng, 1.0, P.margin_px
)
ax = report.line_plot(
    df_place,
    "yaw_deg",
    [c for c in df_place.columns if c.startswith("crlb_deg_j")],
    "excavator base yaw (deg)",
    "CRLB std at 1 px (deg)",
    "Cramér–Rao bound per joint against the base yaw",
)
stage.figure(ax.figure, "placement_crlb")
best_mean, best_worst = (
    df_place.loc[df_place.crlb_deg_mean.idxmin()],
    df_place.loc[df_place.crlb_deg_max.idxmin()],
)
print(
    f"lowest mean bound at yaw {best_mean.yaw_deg:.1f} deg ({best_mean.crlb_deg_mean:.3f} deg); "
    f"lowest worst case at yaw {best_worst.yaw_deg:.1f} deg ({best_worst.crlb_deg_max:.3f} deg); "
    f"used here: {np.degrees(P.excavator_base_yaw_rad):.1f} deg"
)
df_place

# %% [markdown]
# What to look for: the bucket joint (j4) has the largest bound at every yaw, because its
# marker sits only a few centimetres from the bucket's axis, so one pixel is a large angle;
# swing (j1) is seen better the more the base turns, the in-plane joints (j3 most) worse once
# their plane tilts far from the image plane. The printed line names the yaw with the lowest
# mean bound and the one with the lowest worst case; the default keeps `robots.yaml`'s
# −0.45 rad, the pose the stage-02 datasets are rendered with, a compromise between the two.

# %% [markdown]
# ## c. Accuracy against pixel noise, against the CRLB
#
# In-view configurations drawn from each robot's sampling range; true keypoints plus Gaussian
# noise; LM (`scipy.optimize.least_squares`, method `lm`, analytic Jacobian) started from the
# truth perturbed by `init_perturb_deg` (a previous frame or a coarse guess). The solver uses the
# true camera here, so the only error is the estimator's. *Efficient MAE* is what an estimator
# attaining the CRLB would make, `sqrt(2/π)·σ_CRLB`.

# %%
noise = {}
for k, s in specs.items():
    thetas = rc.sample_in_view(s, m_true[k], P.n_configs, rng, P.margin_px)
    noise[k] = rc.noise_study(m_true[k], m_true[k], thetas, ladder, ["lm"], rng, P.init_perturb_deg)
fig, axes = plt.subplots(1, 2, figsize=(12, 4))
for ax, (k, df) in zip(axes, noise.items(), strict=True):
    abs_err = df.assign(
        **{f"|err| {j}": df[f"err_deg_j{i + 1}"].abs() for i, j in enumerate(chains[k].joint_names)}
    )
    report.line_plot(
        abs_err,
        "noise_px",
        [f"|err| {j}" for j in chains[k].joint_names],
        "pixel noise σ (px)",
        "absolute joint error (deg)",
        f"{k}: error against noise",
        ax=ax,
    )
stage.figure(fig, "noise_sweep")
tables = {k: rc.mae_table(df, chains[k].dof) for k, df in noise.items()}
pd.concat(tables, names=["robot"]).round(3)

# %%
ratios = {k: rc.mae_over_crlb(df, "lm", 1.0, chains[k].dof) for k, df in noise.items()}
print("MAE / efficient MAE at 1 px:", {k: round(v, 3) for k, v in ratios.items()})

# %% [markdown]
# Seed 002 reported 3.28° on its real excavator with detected keypoints (Table 4.6); the
# per-joint errors here are what pixel noise alone costs this camera and arm.

# %% [markdown]
# ## d. The alternatives (seed 002 §4.3.2, §4.3.3.2) and robust losses
#
# Same keypoints and starts for every method at `compare_noise_px`: LM (reference), the numpy LM
# of the tracking path, bounded `trf` inside the URDF limits, Huber loss, the 3D distance method
# (keypoints on their back-projected rays; the depths as extra unknowns eliminated in closed
# form) and the OKS-weighted residual with scale `oks_k_px`.

# %%
compare = {}
for k, s in specs.items():
    thetas = rc.sample_in_view(s, m_true[k], P.n_configs, rng, P.margin_px)
    compare[k] = rc.noise_study(
        m_true[k],
        m_true[k],
        thetas,
        [0.0, P.compare_noise_px],
        list(rc.METHODS),
        rng,
        P.init_perturb_deg,
        P.oks_k_px,
        P.huber_px,
    )
cmp_tables = {k: rc.mae_table(df, chains[k].dof) for k, df in compare.items()}
pd.concat(cmp_tables, names=["robot"]).round(3)

# %% [markdown]
# What to look for: without noise every least-squares variant recovers the truth to machine
# precision; with noise the reprojection error (LM, numpy, trf, Huber) sits near the efficient
# MAE. The 3D distance method weights keypoints by depth instead of by pixel, so it is not the
# maximum-likelihood estimate under pixel noise, but our arms span little depth and the
# difference is small here; the thesis's trouble with it came from solving link-length
# equations for the depths, which this form avoids. OKS's redescending loss ignores residuals
# well beyond `k`, so from a start a few degrees off it can stall even without noise (compare
# its 0 px row) — the "highly sensitive free parameter" that made the thesis drop it.

# %% [markdown]
# ## e. Where it breaks
#
# **Hidden keypoints.** Each keypoint hidden in turn. A joint that moves no visible keypoint
# (the bucket without its marker; the Panda's wrist without `ee_kp`) cannot be determined: the
# solver refuses with an error naming the joint instead of returning a guess. Hiding a
# keypoint whose joint is still moved by a later one leaves the problem determined but weaker
# (the bound grows), and near-singular cases are flagged `underdetermined`.

# %%
occl = pd.concat(
    {
        k: rc.occlusion_study(
            m_true[k],
            m_true[k],
            rc.sample_in_view(s, m_true[k], P.occlusion_configs, rng, P.margin_px),
            P.compare_noise_px,
            rng,
            P.init_perturb_deg,
        )
        for k, s in specs.items()
    },
    names=["robot"],
)
occl

# %% [markdown]
# **Cold starts.** The same solve from one fixed start, the middle of the sampling range: the
# problem is not convex, and a start far from the truth can end in another minimum.

# %%
cold = {
    k: rc.cold_start_study(
        m_true[k],
        m_true[k],
        rc.sample_in_view(s, m_true[k], P.n_configs, rng, P.margin_px),
        s.sample_range.mean(axis=1),
        P.compare_noise_px,
        rng,
        P.cold_fail_deg,
    )
    for k, s in specs.items()
}
pd.DataFrame(cold).T

# %% [markdown]
# **The calibrated camera.** The deployed pipeline solves through stage 01's calibrated
# intrinsics and `T_cam_base`; their small errors add a bias the bound does not contain.

# %%
calib = {}
for k, s in specs.items():
    thetas = rc.sample_in_view(s, m_true[k], P.n_configs, rng, P.margin_px)
    calib[k] = rc.mae_table(
        rc.noise_study(m_true[k], m_cal[k], thetas, [0.0, 1.0], ["lm"], rng, P.init_perturb_deg),
        chains[k].dof,
    )
pd.concat(calib, names=["robot"]).round(3)

# %% [markdown]
# ## f. Keypoints found in rendered images
#
# When stage 02's excavator dataset exists, the ArUco centres its generator detected are solved
# (markers it did not find are invisible). When stage 04's detector exists (run with the pass
# schedule `detector_passes`), its keypoints on the
# test images are solved and set beside seed 002 Table 4.6 (VECTOR 3.28°, CRAVES 4.18°,
# RoboPose 5.4°). Either is skipped, with a message, when its input is missing. These sections use
# the excavator at `robots.yaml`'s pose, the one the dataset was rendered with.

# %%
image_metrics = {}
ds, det_path = resolve(P.dataset_dir), resolve(P.detector_path)
spec_ds = robots.load_spec("excavator")
m_ds = kin.ProjectionModel(
    cam_cal, cam_cal.T_cam_world @ spec_ds.T_world_base, kin.chain_from_spec(spec_ds)
)
if (ds / "manifest.json").exists():
    df_aruco = rc.image_keypoints_study(
        ds, P.dataset_split, m_ds, "aruco", P.init_perturb_deg, rng, max_images=P.max_images
    )
    image_metrics["excavator_mae_deg_aruco"] = df_aruco.filter(like="err_deg").abs().mean().mean()
    print(
        f"ArUco centres: {len(df_aruco)} images, {int((df_aruco.error != '').sum())} refused; MAE {image_metrics['excavator_mae_deg_aruco']:.3f} deg"
    )
else:
    print(f"skipped: no dataset at {ds} (run stage 02 for the excavator)")
if det_path.exists() and (ds / "manifest.json").exists():
    df_det = rc.image_keypoints_study(
        ds,
        P.dataset_split,
        m_ds,
        "detector",
        P.init_perturb_deg,
        rng,
        det_path,
        P.detector_image_kind,
        P.detector_min_score,
        P.max_images,
        P.detector_passes,
    )
    image_metrics["excavator_mae_deg_detector"] = df_det.filter(like="err_deg").abs().mean().mean()
    image_metrics.update(
        {
            f"excavator_mae_deg_detector_j{j + 1}": v
            for j, v in enumerate(df_det.filter(like="err_deg").abs().mean())
        }
    )
    print(df_det.filter(like="err_deg").abs().mean())
else:
    print(f"skipped: no detector at {det_path} (stage 04 trains it) or no dataset at {ds}")

# %% [markdown]
# ## g. Trajectories: one to four joints moving (seed 002 Tables 4.2–4.5)
#
# Smooth moves of `traj_segment_s` between random targets with `traj_hold_s` rests, one joint at
# a time ("successive actuation") up to all four at once, sampled at `traj_fs_hz`; every frame is
# solved by the numpy LM warm-started from the previous frame through the *calibrated* camera,
# then filtered by the seed's causal Butterworth. The filter's coefficients are checked against
# eq. 5.2 first.
#
# **Latency as the thesis has it** (§5.5.1: "the latency (≈ 1.33 sec) in the joint
# computation"; eq. 5.2's coefficients are those of a filter at 5 Hz, so estimates came at 5 Hz):
# every estimate arrives `traj_latency_s` after its frame, and a real-time consumer holds, at
# each frame time, the newest estimate that has arrived (`rc.delivered`: at 5 Hz, 1.33 s is
# 7 frames, 1.4 s). Seed 002's tables set its real-time estimates against the motion capture's
# truth at the same instant, so they contain that lag; the "late" rows here do the same
# (`traj_mae_deg_latency_<n>joints`), the others score each estimate against its own frame's
# truth (the estimator alone). The lag costs in proportion to how fast the joints move: our
# segments (`traj_segment_s` between random targets of the sampling range) are a choice, and the
# thesis gives no joint speeds for its trajectories.

# %%
b52, a52 = filters.butterworth(2, 0.7, 5.0)
coeff_err = float(max(np.abs(b52 - filters.EQ_5_2_B).max(), np.abs(a52 - filters.EQ_5_2_A).max()))
b, a = filters.butterworth(P.filter_order, P.filter_cutoff_hz, P.traj_fs_hz)
print(
    f"butter(2, 0.7, fs=5): b = {np.round(b52, 5)}, a = {np.round(a52, 5)}; max |diff| to eq. 5.2: {coeff_err:.2e}"
)
print(f"group delay at DC of the filter used: {filters.group_delay_s(b, a, P.traj_fs_hz):.3f} s")
ex = specs["excavator"]
runs = {}
for m in range(1, chains["excavator"].dof + 1):
    truth = kin.joint_trajectory(
        ex.sample_range[:, 0],
        ex.sample_range[:, 1],
        m,
        P.traj_frames,
        P.traj_fs_hz,
        P.traj_segment_s,
        P.traj_hold_s,
        rng,
    )
    runs[m] = rc.track(
        m_true["excavator"], m_cal["excavator"], truth, P.traj_fs_hz, P.traj_noise_px, rng, b, a
    )
df_track = rc.tracking_table(runs, P.traj_fs_hz, P.traj_latency_s)
df_track.round(3)

# %% [markdown]
# As the estimates arrive, `traj_latency_s` late (the "unfiltered, late" rows), per joint
# beside seed 002's unfiltered rows of Tables 4.2–4.5:

# %%
rc.latency_beside_thesis(df_track).round(2)

# %%
for m in (1, chains["excavator"].dof):
    stage.figure(
        rc.plot_tracking(
            runs[m], chains["excavator"].joint_names, f"excavator, {m} joint(s) moving at once"
        ),
        f"trajectory_{m}",
    )

# %% [markdown]
# Seed 002 (Tables 4.2–4.5, real excavator, detected keypoints) found the error growing with
# the number of moving joints and the filter *raising* the MAE (2.27→2.41° for θ1 with one
# motor): a causal low-pass lags a moving signal by roughly its group delay, and that lag costs
# more than the noise it removes whenever the joints move fast relative to the noise.

# %% [markdown]
# ## h. Solve time per frame
#
# Wall time of each warm-started solve along the four-joint trajectory, on this CPU (2 shared
# cores: another engineer's rendering may slow it; medians are robust to that). The numpy LM is
# the real-time path; scipy's `least_squares` (the reference it is tested against) solves the
# same frames from the same starts. Seed 002 gives no solve time; its ≈1.33 s is a latency of
# the whole joint computation (§5.5.1), with estimates at 5 Hz, not a time per frame.

# %%
r4 = runs[chains["excavator"].dof]
timing = (
    pd.DataFrame({"numpy LM": r4.solve_ms, "scipy least_squares": r4.solve_ms_scipy})
    .describe(percentiles=[0.5, 0.9, 0.99])
    .T
)
timing.round(3)

# %% [markdown]
# ## Metrics
#
# Headline accuracy (`excavator_mae_deg_noise1px`, its ratio to the CRLB) is the estimator alone
# (true camera); `_calibrated` solves through stage 01's camera. Targets and paper anchors:
# `src/kpwork/assets/anchors.yaml`.

# %%
metrics = rc.stage_metrics(
    checks,
    chains,
    tables,
    ratios,
    calib,
    cmp_tables,
    cold,
    P.compare_noise_px,
    ladder,
    df_track,
    filters.group_delay_s(b, a, P.traj_fs_hz),
    coeff_err,
    r4,
    image_metrics,
)
doc = stage.finish(metrics)
report.comparison_table(doc)
