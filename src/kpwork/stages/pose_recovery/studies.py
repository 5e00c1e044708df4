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

from ... import filters, pose
from ... import geometry as geo
from ... import kinematics as kin
from ...robots import PybulletRobot, RobotSpec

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
            rot = max(
                rot,
                max(
                    geo.rotation_angle_deg(a[:3, :3], b[:3, :3])
                    for a, b in zip(T, T_ref, strict=True)
                ),
            )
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
        JP_fd = np.stack(
            [(model.keypoints(th + e)[0] - model.keypoints(th - e)[0]) / (2 * h) for e in steps],
            axis=-1,
        )
        Ju_fd = np.stack([(model(th + e)[0] - model(th - e)[0]) / (2 * h) for e in steps], axis=-1)
        worst = max(
            worst,
            np.linalg.norm(JP - JP_fd) / np.linalg.norm(JP_fd),
            np.linalg.norm(Ju - Ju_fd) / np.linalg.norm(Ju_fd),
        )
    return float(worst)


def sample_in_view(
    spec: RobotSpec,
    model: kin.ProjectionModel,
    n: int,
    rng: np.random.Generator,
    margin_px: float = 10.0,
    max_tries: int = 100,
) -> np.ndarray:
    """(n, dof) configurations from ``spec.sample_range`` whose keypoints all lie in front of
    the camera and at least ``margin_px`` inside the image. Raises if too few are found."""
    cam = model.camera
    out = []
    for _ in range(max_tries):
        for th in spec.sample_q(rng, 4 * n):
            uv, Z, _ = model(th)
            if (
                np.all(Z > 0.05)
                and np.all(uv >= margin_px)
                and np.all(uv[:, 0] <= cam.width - 1 - margin_px)
                and np.all(uv[:, 1] <= cam.height - 1 - margin_px)
            ):
                out.append(th)
                if len(out) == n:
                    return np.array(out)
    raise ValueError(
        f"robot {spec.name!r}: only {len(out)} of {n} sampled configurations keep "
        f"all keypoints in the image (margin {margin_px} px)"
    )


def solve(
    method: str,
    uv,
    visible,
    model: kin.ProjectionModel,
    init,
    oks_k_px: float = 5.0,
    huber_px: float = 2.0,
) -> pose.JointSolution:
    """One solve by ``method`` (one of :data:`METHODS`) through the model's camera and pose."""
    cam, T, ch = model.camera, model.T_cam_base, model.chain
    if method == "lm":
        return pose.joint_angles(uv, visible, cam, T, ch, init, model=model)
    if method == "numpy":
        return pose.joint_angles(uv, visible, cam, T, ch, init, solver="numpy", model=model)
    if method == "trf_limits":
        return pose.joint_angles(uv, visible, cam, T, ch, init, bounds="limits", model=model)
    if method == "huber":
        return pose.joint_angles(
            uv, visible, cam, T, ch, init, loss="huber", f_scale_px=huber_px, model=model
        )
    if method == "dist3d":
        return pose.joint_angles_3d(uv, visible, cam, T, ch, init)
    if method == "oks":
        return pose.joint_angles_oks(uv, visible, cam, T, ch, init, k_px=oks_k_px)
    raise ValueError(f"unknown method {method!r}; choose from {METHODS}")


def noise_study(
    model_true: kin.ProjectionModel,
    model_solve: kin.ProjectionModel,
    thetas: np.ndarray,
    noise_px: list[float],
    methods: list[str],
    rng: np.random.Generator,
    init_perturb_deg: float,
    oks_k_px: float = 5.0,
    huber_px: float = 2.0,
) -> pd.DataFrame:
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
            crlb = pose.joint_crlb(
                model_solve.camera, model_solve.T_cam_base, model_solve.chain, th, max(sigma, 1e-12)
            )
            sd = np.degrees(np.sqrt(np.diag(crlb))) if sigma > 0 else np.zeros(n)
            for m in methods:
                row = {"noise_px": sigma, "config": c, "method": m, "error": ""}
                try:
                    e = np.degrees(
                        wrap(solve(m, uv, None, model_solve, init, oks_k_px, huber_px).theta - th)
                    )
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


def cold_start_study(
    model_true: kin.ProjectionModel,
    model_solve: kin.ProjectionModel,
    thetas: np.ndarray,
    init: np.ndarray,
    noise_px: float,
    rng: np.random.Generator,
    fail_deg: float,
) -> dict[str, float]:
    """Solves from one fixed start (e.g. the middle of the range): the fraction whose worst
    joint error exceeds ``fail_deg`` (local minima), and the MAE of the others."""
    errs = []
    for th in thetas:
        uv = model_true(th)[0] + rng.normal(0.0, noise_px, (model_true.chain.n_keypoints, 2))
        errs.append(np.degrees(np.abs(wrap(solve("lm", uv, None, model_solve, init).theta - th))))
    errs = np.array(errs)
    ok = errs.max(axis=1) <= fail_deg
    return {
        "fail_rate": float(1 - ok.mean()),
        "mae_deg_converged": float(errs[ok].mean()) if ok.any() else float("nan"),
    }


def occlusion_study(
    model_true: kin.ProjectionModel,
    model_solve: kin.ProjectionModel,
    thetas: np.ndarray,
    noise_px: float,
    rng: np.random.Generator,
    init_perturb_deg: float,
) -> pd.DataFrame:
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
            sds.append(
                np.degrees(
                    np.sqrt(
                        np.diag(
                            pose.joint_crlb(
                                model_solve.camera, model_solve.T_cam_base, ch, th, noise_px, vis
                            )
                        )
                    )
                )
            )
        rows.append(
            {
                "hidden": "none" if hide is None else ch.names[hide],
                "refused": refused / len(thetas),
                "flagged": flagged / len(thetas),
                "mae_deg": float(np.mean(errs)) if errs else np.nan,
                "crlb_deg": float(np.mean(sds)) if sds else np.nan,
                "message": msg,
            }
        )
    return pd.DataFrame(rows)


def placement_study(
    robot: str,
    yaws_rad: list[float],
    camera,
    T_cam_world: np.ndarray,
    n: int,
    rng: np.random.Generator,
    noise_px: float,
    margin_px: float = 10.0,
) -> pd.DataFrame:
    """Cramér–Rao bound per joint (deg) against the base yaw of the robot in the world.

    For each yaw, ``robot`` is loaded with its default base position and roll/pitch and that
    yaw, ``n`` in-view configurations are drawn and the bound's standard deviations averaged.
    A yaw with too few in-view configurations gives a row of NaN. Rows:
    ``yaw_deg, crlb_deg_j<i>, crlb_deg_mean, crlb_deg_max`` (worst joint of worst config).
    """
    from ...robots import load_spec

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
        sd = np.degrees(
            np.sqrt(
                np.array(
                    [
                        np.diag(pose.joint_crlb(camera, model.T_cam_base, ch, th, noise_px))
                        for th in thetas
                    ]
                )
            )
        )  # (n, dof)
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


def track(
    model_true: kin.ProjectionModel,
    model_solve: kin.ProjectionModel,
    truth: np.ndarray,
    fs_hz: float,
    noise_px: float,
    rng: np.random.Generator,
    b: np.ndarray,
    a: np.ndarray,
    xtol: float = 1e-10,
) -> Tracked:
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
        s = pose.joint_angles(
            uv, None, cam, Tcb, ch, prev, solver="numpy", xtol=xtol, model=model_solve
        )
        t1 = time.perf_counter()
        pose.joint_angles(
            uv, None, cam, Tcb, ch, prev, solver="scipy", xtol=xtol, model=model_solve
        )
        t2 = time.perf_counter()
        ms[i], ms_ref[i] = (t1 - t0) * 1e3, (t2 - t1) * 1e3
        est[i] = prev = s.theta
    return Tracked(
        t_s=np.arange(T) / fs_hz,
        truth=truth,
        estimate=est,
        filtered=filters.filter_causal(est, b, a),
        solve_ms=ms,
        solve_ms_scipy=ms_ref,
    )


def delivered(x: np.ndarray, latency_s: float, fs_hz: float) -> np.ndarray:
    """What a consumer holds at each frame time of ``x`` (T, n) when every estimate arrives
    ``latency_s`` after its frame: at frame i, the newest estimate j with j / fs + latency <=
    i / fs (seed 002 §5.5.1: estimates at 5 Hz, 1.33 s late). Rows before the first arrival are
    NaN."""
    x = np.asarray(x, dtype=float)
    lag = int(np.ceil(latency_s * fs_hz - 1e-9))  # frames: j <= i - latency * fs
    out = np.full_like(x, np.nan)
    if lag < len(x):
        out[lag:] = x[: len(x) - lag]
    return out


def tracking_table(
    runs: dict[int, Tracked], fs_hz: float, latency_s: float | None = None
) -> pd.DataFrame:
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
            sig += [
                ("unfiltered, late", delivered(r.estimate, latency_s, fs_hz)),
                ("filtered, late", delivered(r.filtered, latency_s, fs_hz)),
            ]
        for kind, x in sig:
            e = np.degrees(np.nanmean(np.abs(wrap(x - r.truth)), axis=0))
            row = {"moving": m, "signal": kind}
            row.update({f"mae_deg_j{j + 1}": e[j] for j in range(n)})
            row["mae_deg_mean"] = float(e.mean())
            rows.append(row)
        delays = [
            filters.measured_delay_s(r.estimate[:, j], r.filtered[:, j], fs_hz)
            for j in range(n)
            if np.ptp(r.truth[:, j]) > 0
        ]
        rows[len(rows) - len(sig) + 1]["delay_s"] = (
            float(np.nanmedian(delays)) if delays else np.nan
        )  # on the filtered row
    return pd.DataFrame(rows)


def plot_tracking(r: Tracked, joint_names, title: str):
    """Matplotlib figure: truth, estimate and filtered estimate (deg) against time, per joint."""
    import matplotlib.pyplot as plt

    n = r.truth.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(11, 1.9 * n), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(r.t_s, np.degrees(r.truth[:, j]), "k-", lw=1.2, label="ground truth")
        ax.plot(
            r.t_s, np.degrees(r.estimate[:, j]), ".", ms=2.5, color="tab:blue", label="estimated"
        )
        ax.plot(
            r.t_s, np.degrees(r.filtered[:, j]), "-", lw=1.0, color="tab:orange", label="filtered"
        )
        ax.set_ylabel(f"{joint_names[j]} (deg)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title, fontsize=10)
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig
