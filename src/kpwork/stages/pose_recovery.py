"""Studies of joint-angle recovery from keypoints (notebook 05): checks, noise sweeps, the
Cramér–Rao comparison, occlusions, trajectories with the seed's filter, solve time.

Keypoints are the true marker centres projected by the *true* camera plus seeded Gaussian
pixel noise; the solver sees either the same camera (to measure the estimator alone) or the
calibrated one (the pipeline as deployed). Angles are radians inside; the tables this module
returns carry degrees in columns named ``*_deg`` (the report edge).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pybullet as pb
from scipy.spatial.transform import Rotation

from .. import filters, pose
from .. import geometry as geo
from .. import kinematics as kin
from ..robots import PybulletRobot, RobotSpec

METHODS = ("lm", "numpy", "trf_limits", "huber", "dist3d", "oks")
_SQRT_2_PI = np.sqrt(2.0 / np.pi)  # E|e| = sqrt(2/pi) * sigma for Gaussian e


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into [-pi, pi): a joint error of 2 pi is no error."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def fk_check(spec: RobotSpec, chain: kin.PoeChain, thetas: np.ndarray) -> dict[str, float]:
    """Largest keypoint position (m) and rotation (deg) error of :func:`kinematics.fk` against
    pybullet's ``getLinkState`` at each of ``thetas`` (N, n)."""
    client = pb.connect(pb.DIRECT)
    try:
        robot = PybulletRobot(spec, client)
        T_base_world = geo.inverse(spec.T_world_base)
        pos, rot = 0.0, 0.0
        for th in thetas:
            robot.set_q(th)
            T_ref = T_base_world @ robot.T_world_markers()  # (K, 4, 4)
            T = kin.fk(chain, th)
            pos = max(pos, float(np.linalg.norm(T[:, :3, 3] - T_ref[:, :3, 3], axis=1).max()))
            rot = max(rot, max(geo.rotation_angle_deg(a[:3, :3], b[:3, :3])
                               for a, b in zip(T, T_ref, strict=True)))
    finally:
        pb.disconnect(client)
    return {"fk_max_err_m": pos, "fk_max_rot_err_deg": rot}


def jacobian_check(model: kin.ProjectionModel, thetas: np.ndarray, h: float = 1e-6) -> float:
    """Largest relative error ``|J - J_fd|_F / |J_fd|_F`` over ``thetas`` (N, n) of the
    analytic keypoint-position and projection Jacobians against central differences."""
    worst = 0.0
    n = model.chain.dof
    for th in thetas:
        P, JP = model.keypoints(th)
        _, _, Ju = model(th)
        steps = np.eye(n) * h
        JP_fd = np.stack([(model.keypoints(th + e)[0] - model.keypoints(th - e)[0]) / (2 * h)
                          for e in steps], axis=-1)
        Ju_fd = np.stack([(model(th + e)[0] - model(th - e)[0]) / (2 * h) for e in steps],
                         axis=-1)
        worst = max(worst, np.linalg.norm(JP - JP_fd) / np.linalg.norm(JP_fd),
                    np.linalg.norm(Ju - Ju_fd) / np.linalg.norm(Ju_fd))
    return float(worst)


def sample_in_view(spec: RobotSpec, model: kin.ProjectionModel, n: int,
                   rng: np.random.Generator, margin_px: float = 10.0,
                   max_tries: int = 100) -> np.ndarray:
    """(n, dof) configurations from ``spec.sample_range`` whose keypoints all lie in front of
    the camera and at least ``margin_px`` inside the image. Raises if too few are found."""
    cam = model.camera
    out = []
    for _ in range(max_tries):
        for th in spec.sample_q(rng, 4 * n):
            uv, Z, _ = model(th)
            if np.all(Z > 0.05) and np.all(uv >= margin_px) and \
                    np.all(uv[:, 0] <= cam.width - 1 - margin_px) and \
                    np.all(uv[:, 1] <= cam.height - 1 - margin_px):
                out.append(th)
                if len(out) == n:
                    return np.array(out)
    raise ValueError(f"robot {spec.name!r}: only {len(out)} of {n} sampled configurations keep "
                     f"all keypoints in the image (margin {margin_px} px)")


def solve(method: str, uv, visible, model: kin.ProjectionModel, init,
          oks_k_px: float = 5.0, huber_px: float = 2.0) -> pose.JointSolution:
    """One solve by ``method`` (one of :data:`METHODS`) through the model's camera and pose."""
    cam, T, ch = model.camera, model.T_cam_base, model.chain
    if method == "lm":
        return pose.joint_angles(uv, visible, cam, T, ch, init, model=model)
    if method == "numpy":
        return pose.joint_angles(uv, visible, cam, T, ch, init, solver="numpy", model=model)
    if method == "trf_limits":
        return pose.joint_angles(uv, visible, cam, T, ch, init, bounds="limits", model=model)
    if method == "huber":
        return pose.joint_angles(uv, visible, cam, T, ch, init, loss="huber",
                                 f_scale_px=huber_px, model=model)
    if method == "dist3d":
        return pose.joint_angles_3d(uv, visible, cam, T, ch, init)
    if method == "oks":
        return pose.joint_angles_oks(uv, visible, cam, T, ch, init, k_px=oks_k_px)
    raise ValueError(f"unknown method {method!r}; choose from {METHODS}")


def noise_study(model_true: kin.ProjectionModel, model_solve: kin.ProjectionModel,
                thetas: np.ndarray, noise_px: list[float], methods: list[str],
                rng: np.random.Generator, init_perturb_deg: float, oks_k_px: float = 5.0,
                huber_px: float = 2.0) -> pd.DataFrame:
    """Joint errors against pixel noise: one row per (noise, configuration, method).

    Keypoints: ``model_true`` projections of ``thetas`` (N, n) plus N(0, noise^2) per pixel
    coordinate (the same draw for every method). Start: the truth perturbed by
    N(0, init_perturb_deg^2) per joint (a previous frame or coarse guess). Columns:
    ``noise_px, config, method, err_deg_j<i>`` (signed, wrapped), ``crlb_deg_j<i>`` (the
    bound's standard deviation for the *solver's* camera and that noise), ``error`` (the
    :class:`~kpwork.pose.PoseError` text when the solve refused).
    """
    n = model_true.chain.dof
    rows = []
    for sigma in noise_px:
        for c, th in enumerate(thetas):
            uv = model_true(th)[0] + rng.normal(0.0, sigma, (model_true.chain.n_keypoints, 2))
            init = th + np.radians(init_perturb_deg) * rng.normal(size=n)
            crlb = pose.joint_crlb(model_solve.camera, model_solve.T_cam_base,
                                   model_solve.chain, th, max(sigma, 1e-12))
            sd = np.degrees(np.sqrt(np.diag(crlb))) if sigma > 0 else np.zeros(n)
            for m in methods:
                row = {"noise_px": sigma, "config": c, "method": m, "error": ""}
                try:
                    e = np.degrees(wrap(solve(m, uv, None, model_solve, init, oks_k_px,
                                              huber_px).theta - th))
                except pose.PoseError as ex:
                    e, row["error"] = np.full(n, np.nan), str(ex)
                row.update({f"err_deg_j{j + 1}": e[j] for j in range(n)})
                row.update({f"crlb_deg_j{j + 1}": sd[j] for j in range(n)})
                rows.append(row)
    return pd.DataFrame(rows)


def mae_table(df: pd.DataFrame, n: int) -> pd.DataFrame:
    """Mean absolute error (deg) per joint and over joints, by method and noise."""
    cols = [f"err_deg_j{j + 1}" for j in range(n)]
    out = df.assign(**{c: df[c].abs() for c in cols}).groupby(["method", "noise_px"])[cols].mean()
    out["mean"] = out[cols].mean(axis=1)
    crlb = df.groupby(["method", "noise_px"])[[f"crlb_deg_j{j + 1}" for j in range(n)]].mean()
    out["efficient_mae"] = _SQRT_2_PI * crlb.mean(axis=1)
    return out


def mae_over_crlb(df: pd.DataFrame, method: str, noise_px: float, n: int) -> float:
    """Estimator MAE over the MAE an efficient (CRLB-attaining) estimator would have.

    ``mean |err|`` over configurations and joints divided by ``sqrt(2/pi) * mean sigma_CRLB``
    (for Gaussian errors E|e| = sqrt(2/pi) sigma): 1 is optimal, below 1 is possible only
    through bias or luck.
    """
    d = df[(df.method == method) & np.isclose(df.noise_px, noise_px)]
    err = d[[f"err_deg_j{j + 1}" for j in range(n)]].abs().to_numpy()
    sd = d[[f"crlb_deg_j{j + 1}" for j in range(n)]].to_numpy()
    return float(np.mean(err) / (_SQRT_2_PI * np.mean(sd)))


def cold_start_study(model_true: kin.ProjectionModel, model_solve: kin.ProjectionModel,
                     thetas: np.ndarray, init: np.ndarray, noise_px: float,
                     rng: np.random.Generator, fail_deg: float) -> dict[str, float]:
    """Solves from one fixed start (e.g. the middle of the range): the fraction whose worst
    joint error exceeds ``fail_deg`` (local minima), and the MAE of the others."""
    errs = []
    for th in thetas:
        uv = model_true(th)[0] + rng.normal(0.0, noise_px, (model_true.chain.n_keypoints, 2))
        errs.append(np.degrees(np.abs(wrap(solve("lm", uv, None, model_solve, init).theta - th))))
    errs = np.array(errs)
    ok = errs.max(axis=1) <= fail_deg
    return {"fail_rate": float(1 - ok.mean()),
            "mae_deg_converged": float(errs[ok].mean()) if ok.any() else float("nan")}


def occlusion_study(model_true: kin.ProjectionModel, model_solve: kin.ProjectionModel,
                    thetas: np.ndarray, noise_px: float, rng: np.random.Generator,
                    init_perturb_deg: float) -> pd.DataFrame:
    """Hide each keypoint in turn: what the solver says and the errors it makes.

    One row per hidden keypoint (``none`` first): ``refused`` (fraction of solves that raised
    :class:`~kpwork.pose.PoseError`), ``flagged`` (under-determined flag), ``mae_deg``, and
    ``crlb_deg`` (mean bound over joints); the refusal message as ``message``.
    """
    ch = model_true.chain
    rows = []
    for hide in [None, *range(ch.n_keypoints)]:
        vis = np.ones(ch.n_keypoints, bool)
        if hide is not None:
            vis[hide] = False
        refused = flagged = 0
        errs, sds, msg = [], [], ""
        for th in thetas:
            uv = model_true(th)[0] + rng.normal(0.0, noise_px, (ch.n_keypoints, 2))
            uv[~vis] = np.nan
            init = th + np.radians(init_perturb_deg) * rng.normal(size=ch.dof)
            try:
                s = solve("lm", uv, vis, model_solve, init)
            except pose.PoseError as ex:
                refused += 1
                msg = str(ex)
                continue
            flagged += s.underdetermined
            errs.append(np.degrees(np.abs(wrap(s.theta - th))))
            sds.append(np.degrees(np.sqrt(np.diag(pose.joint_crlb(
                model_solve.camera, model_solve.T_cam_base, ch, th, noise_px, vis)))))
        rows.append({"hidden": "none" if hide is None else ch.names[hide],
                     "refused": refused / len(thetas), "flagged": flagged / len(thetas),
                     "mae_deg": float(np.mean(errs)) if errs else np.nan,
                     "crlb_deg": float(np.mean(sds)) if sds else np.nan, "message": msg})
    return pd.DataFrame(rows)


def placement_study(robot: str, yaws_rad: list[float], camera, T_cam_world: np.ndarray,
                    n: int, rng: np.random.Generator, noise_px: float,
                    margin_px: float = 10.0) -> pd.DataFrame:
    """Cramér–Rao bound per joint (deg) against the base yaw of the robot in the world.

    For each yaw, ``robot`` is loaded with its default base position and roll/pitch and that
    yaw, ``n`` in-view configurations are drawn and the bound's standard deviations averaged.
    A yaw with too few in-view configurations gives a row of NaN. Rows:
    ``yaw_deg, crlb_deg_j<i>, crlb_deg_mean, crlb_deg_max`` (worst joint of worst config).
    """
    from ..robots import load_spec

    rows = []
    for yaw in yaws_rad:
        rpy = load_spec(robot).T_world_base[:3, :3]
        roll, pitch, _ = Rotation.from_matrix(rpy).as_euler("xyz")
        spec = load_spec(robot, base_rpy=[roll, pitch, yaw])
        ch = kin.chain_from_spec(spec)
        model = kin.ProjectionModel(camera, T_cam_world @ spec.T_world_base, ch)
        try:
            thetas = sample_in_view(spec, model, n, rng, margin_px)
        except ValueError:
            rows.append({"yaw_deg": np.degrees(yaw)})
            continue
        sd = np.degrees(np.sqrt(np.array([np.diag(pose.joint_crlb(
            camera, model.T_cam_base, ch, th, noise_px)) for th in thetas])))  # (n, dof)
        row = {"yaw_deg": float(np.degrees(yaw))}
        row.update({f"crlb_deg_j{j + 1}": float(sd[:, j].mean()) for j in range(ch.dof)})
        row["crlb_deg_mean"] = float(sd.mean())
        row["crlb_deg_max"] = float(sd.max())
        rows.append(row)
    return pd.DataFrame(rows)


@dataclass
class Tracked:
    """One trajectory tracked frame by frame."""

    t_s: np.ndarray  # (T,)
    truth: np.ndarray  # (T, n) rad
    estimate: np.ndarray  # (T, n) rad, unfiltered
    filtered: np.ndarray  # (T, n) rad, causal Butterworth
    solve_ms: np.ndarray  # (T,) wall time of each warm-started solve
    solve_ms_scipy: np.ndarray  # (T,) the scipy reference on the same frames


def track(model_true: kin.ProjectionModel, model_solve: kin.ProjectionModel,
          truth: np.ndarray, fs_hz: float, noise_px: float, rng: np.random.Generator,
          b: np.ndarray, a: np.ndarray, xtol: float = 1e-10) -> Tracked:
    """Track ``truth`` (T, n): each frame solved warm-started from the previous solution by
    the numpy LM (timed), by the scipy reference from the same start (timed), then filtered."""
    T, n = truth.shape
    est = np.empty_like(truth)
    ms, ms_ref = np.empty(T), np.empty(T)
    cam, Tcb, ch = model_solve.camera, model_solve.T_cam_base, model_solve.chain
    prev = truth[0].copy()  # the first frame starts from its true angles (a known home)
    for i, th in enumerate(truth):
        uv = model_true(th)[0] + rng.normal(0.0, noise_px, (ch.n_keypoints, 2))
        t0 = time.perf_counter()
        s = pose.joint_angles(uv, None, cam, Tcb, ch, prev, solver="numpy", xtol=xtol,
                              model=model_solve)
        t1 = time.perf_counter()
        pose.joint_angles(uv, None, cam, Tcb, ch, prev, solver="scipy", xtol=xtol,
                          model=model_solve)
        t2 = time.perf_counter()
        ms[i], ms_ref[i] = (t1 - t0) * 1e3, (t2 - t1) * 1e3
        est[i] = prev = s.theta
    return Tracked(t_s=np.arange(T) / fs_hz, truth=truth, estimate=est,
                   filtered=filters.filter_causal(est, b, a), solve_ms=ms, solve_ms_scipy=ms_ref)


def delivered(x: np.ndarray, latency_s: float, fs_hz: float) -> np.ndarray:
    """What a consumer holds at each frame time of ``x`` (T, n) when every estimate arrives
    ``latency_s`` after its frame: at frame i, the newest estimate j with j / fs + latency <=
    i / fs (seed 002 §5.5.1: estimates at 5 Hz, 1.33 s late). Rows before the first arrival are
    NaN."""
    x = np.asarray(x, dtype=float)
    lag = int(np.ceil(latency_s * fs_hz - 1e-9))  # frames: j <= i - latency * fs
    out = np.full_like(x, np.nan)
    if lag < len(x):
        out[lag:] = x[:len(x) - lag]
    return out


def tracking_table(runs: dict[int, Tracked], fs_hz: float,
                   latency_s: float | None = None) -> pd.DataFrame:
    """Per number of moving joints: MAE (deg) per joint unfiltered and filtered (seed 002
    Tables 4.2-4.5), and the filter's delay measured on each moving joint (s). With
    ``latency_s``, two more rows: each signal as it arrives ``latency_s`` late
    (:func:`delivered`) against the truth at the time it arrives, over the frames after the
    first arrival (seed 002's real-time tables compare its estimates, late as they were, with
    the motion capture's truth)."""
    rows = []
    for m, r in runs.items():
        n = r.truth.shape[1]
        sig = [("unfiltered", r.estimate), ("filtered", r.filtered)]
        if latency_s is not None:
            sig += [("unfiltered, late", delivered(r.estimate, latency_s, fs_hz)),
                    ("filtered, late", delivered(r.filtered, latency_s, fs_hz))]
        for kind, x in sig:
            e = np.degrees(np.nanmean(np.abs(wrap(x - r.truth)), axis=0))
            row = {"moving": m, "signal": kind}
            row.update({f"mae_deg_j{j + 1}": e[j] for j in range(n)})
            row["mae_deg_mean"] = float(e.mean())
            rows.append(row)
        delays = [filters.measured_delay_s(r.estimate[:, j], r.filtered[:, j], fs_hz)
                  for j in range(n) if np.ptp(r.truth[:, j]) > 0]
        rows[len(rows) - len(sig) + 1]["delay_s"] = \
            float(np.nanmedian(delays)) if delays else np.nan  # on the filtered row
    return pd.DataFrame(rows)


def plot_tracking(r: Tracked, joint_names, title: str):
    """Matplotlib figure: truth, estimate and filtered estimate (deg) against time, per joint."""
    import matplotlib.pyplot as plt

    n = r.truth.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(11, 1.9 * n), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(r.t_s, np.degrees(r.truth[:, j]), "k-", lw=1.2, label="ground truth")
        ax.plot(r.t_s, np.degrees(r.estimate[:, j]), ".", ms=2.5, color="tab:blue",
                label="estimated")
        ax.plot(r.t_s, np.degrees(r.filtered[:, j]), "-", lw=1.0, color="tab:orange",
                label="filtered")
        ax.set_ylabel(f"{joint_names[j]} (deg)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title, fontsize=10)
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def image_keypoints_study(dataset_dir, split: str, model_solve: kin.ProjectionModel,
                          source: str, init_perturb_deg: float, rng: np.random.Generator,
                          detector_path=None, image_kind: str = "clean",
                          min_score: float = 0.5, max_images: int | None = None,
                          passes: str = "checkpoint", robot: str | None = None
                          ) -> pd.DataFrame:
    """Joint errors from keypoints found in a dataset's rendered images.

    ``source="aruco"``: the marker centres the dataset generator detected (manifest ``uv``;
    a marker not found is invisible). ``source="detector"``: ``kpwork.detector``'s
    ``Detector.load(detector_path).predict(image)`` (K, 3) x, y, score on the
    ``<split>/<image_kind>/`` images, with the pass schedule ``passes``
    (``kpwork.detector.load_with_passes``); a score below ``min_score`` hides the keypoint.
    The detector must be one of ``robot``, by default the robot the dataset's manifest names:
    a checkpoint that records another robot is refused (``DetectorError`` naming it). Rows:
    ``image, err_deg_j<i>, n_visible, error`` (refusal message, e.g. too few keypoints).
    """
    from pathlib import Path

    from ..datasets import load_manifest, read_rgb

    root = Path(dataset_dir)
    man = load_manifest(root)
    recs = man["images"][split][:max_images]
    ch = model_solve.chain
    det = None
    if source == "detector":
        from ..detector import load_with_passes  # issue 5: exists once the detector is trained

        if robot is None:
            robot = man.get("identity", {}).get("robot", {}).get("name")
        det = load_with_passes(detector_path, passes, robot=robot)
    elif source != "aruco":
        raise ValueError(f"source must be 'aruco' or 'detector', got {source!r}")
    rows = []
    for rec in recs:
        th = np.asarray(rec["q"], dtype=float)
        if det is None:
            uv = np.array([m["uv"] if m.get("uv") is not None else [np.nan, np.nan]
                           for m in rec["markers"]], dtype=float)
        else:
            out = np.asarray(det.predict(read_rgb(root / split / image_kind
                                                  / f"{rec['id']:06d}.png")), dtype=float)
            uv = np.where(out[:, 2:3] >= min_score, out[:, :2], np.nan)
        vis = np.all(np.isfinite(uv), axis=1)
        row = {"image": rec["id"], "n_visible": int(vis.sum()), "error": ""}
        init = th + np.radians(init_perturb_deg) * rng.normal(size=ch.dof)
        try:
            e = np.degrees(wrap(solve("lm", uv, vis, model_solve, init).theta - th))
        except pose.PoseError as ex:
            e, row["error"] = np.full(ch.dof, np.nan), str(ex)
        row.update({f"err_deg_j{j + 1}": e[j] for j in range(ch.dof)})
        rows.append(row)
    return pd.DataFrame(rows)


def check_stage_params(P) -> None:
    """Cross-key checks of notebook 05's parameters (the schema checks each key alone)."""
    from ..params import ParamsError, parse_list

    if not any(np.isclose(parse_list(P.noise_ladder_px), 1.0)):
        raise ParamsError(f"noise_ladder_px {P.noise_ladder_px!r} must contain 1.0: the "
                          "headline metrics are at 1 px")
    if not P.filter_cutoff_hz < P.traj_fs_hz / 2:
        raise ParamsError(f"filter_cutoff_hz {P.filter_cutoff_hz} must be below half of "
                          f"traj_fs_hz {P.traj_fs_hz}")


#: seed 002 Tables 4.2-4.5, unfiltered MAE per joint (deg), by the number of motors moving
TABLES_4_2_TO_4_5 = {1: (2.270, 0.836, 2.405, 5.192), 2: (3.020, 1.437, 2.411, 4.316),
                     3: (4.832, 1.072, 3.276, 5.188), 4: (4.552, 1.346, 2.353, 4.899)}


def trajectory_metrics(df_track: pd.DataFrame) -> dict:
    """Notebook 05's trajectory metrics from :func:`tracking_table`: per number m of moving
    joints the mean over joints of the MAE unfiltered and filtered
    (``excavator_traj<m>_mae_deg_*``, no latency) and, when the table has them, as the
    estimates arrive late (``traj_mae_deg_latency_<m>joints``, unfiltered, beside seed 002
    Tables 4.2-4.5, and ``traj_mae_deg_latency_filtered_<m>joints``)."""
    out = {}
    for m in sorted(df_track.moving.unique()):
        rows = df_track[df_track.moving == m].set_index("signal")
        out[f"excavator_traj{m}_mae_deg_unfiltered"] = rows.loc["unfiltered", "mae_deg_mean"]
        out[f"excavator_traj{m}_mae_deg_filtered"] = rows.loc["filtered", "mae_deg_mean"]
        if "unfiltered, late" in rows.index:
            out[f"traj_mae_deg_latency_{m}joints"] = rows.loc["unfiltered, late", "mae_deg_mean"]
            out[f"traj_mae_deg_latency_filtered_{m}joints"] = \
                rows.loc["filtered, late", "mae_deg_mean"]
    return out


def latency_beside_thesis(df_track: pd.DataFrame) -> pd.DataFrame:
    """Per number of moving joints, the late unfiltered MAE per joint beside seed 002's
    (Tables 4.2-4.5), and their means."""
    rows = []
    for m, thesis in TABLES_4_2_TO_4_5.items():
        r = df_track[(df_track.moving == m) & (df_track.signal == "unfiltered, late")]
        if r.empty:
            continue
        n = len(thesis)
        ours = [float(r[f"mae_deg_j{j + 1}"].iloc[0]) for j in range(n)]
        rows.append({"moving": m, **{f"ours_j{j + 1}": ours[j] for j in range(n)},
                     **{f"thesis_j{j + 1}": thesis[j] for j in range(n)},
                     "ours_mean": float(np.mean(ours)), "thesis_mean": float(np.mean(thesis))})
    return pd.DataFrame(rows)


def stage_metrics(checks: dict, chains: dict, tables: dict, ratios: dict, calib: dict,
                  cmp_tables: dict, cold: dict, compare_noise_px: float, ladder,
                  df_track: pd.DataFrame, filter_group_delay_s: float, coeff_err: float,
                  r4: Tracked, image_metrics: dict) -> dict:
    """Notebook 05's metrics from its studies (keys as ``tests/test_notebooks.py`` and
    ``anchors.yaml`` name them)."""
    metrics = {"fk_max_err_m": max(c["fk_max_err_m"] for c in checks.values()),
               "fk_max_rot_err_deg": max(c["fk_max_rot_err_deg"] for c in checks.values()),
               "jacobian_max_rel_err": max(c["jacobian_max_rel_err"] for c in checks.values())}
    for k in chains:
        n, t = chains[k].dof, tables[k].loc["lm"]
        metrics[f"{k}_mae_deg_noise1px"] = t.loc[1.0, "mean"]
        metrics.update({f"{k}_mae_deg_noise1px_j{j + 1}": t.loc[1.0, f"err_deg_j{j + 1}"]
                        for j in range(n)})
        metrics[f"{k}_mae_over_crlb_noise1px"] = ratios[k]
        metrics[f"{k}_mae_deg_noise0px"] = t.loc[0.0, "mean"] if 0.0 in t.index else np.nan
        metrics[f"{k}_mae_deg_noise{ladder[-1]:g}px"] = t.loc[ladder[-1], "mean"]
        metrics[f"{k}_mae_deg_noise1px_calibrated"] = calib[k].loc[("lm", 1.0), "mean"]
        for meth in ("dist3d", "oks", "huber", "trf_limits"):
            metrics[f"{k}_mae_deg_{meth}"] = cmp_tables[k].loc[(meth, compare_noise_px), "mean"]
        metrics[f"{k}_cold_start_fail_rate"] = cold[k]["fail_rate"]
    metrics.update(trajectory_metrics(df_track))
    metrics["filter_delay_s"] = float(np.nanmedian(df_track["delay_s"]))
    metrics["filter_group_delay_s"] = filter_group_delay_s
    metrics["butterworth_coeff_max_abs_err"] = coeff_err
    metrics["solve_ms_median"] = float(np.median(r4.solve_ms))
    metrics["solve_ms_p99"] = float(np.percentile(r4.solve_ms, 99))
    metrics["solve_ms_median_scipy"] = float(np.median(r4.solve_ms_scipy))
    metrics["solve_ms_p99_scipy"] = float(np.percentile(r4.solve_ms_scipy, 99))
    metrics.update(image_metrics)
    return metrics
