"""Uncalibrated image-based visual servoing of the planar Panda (seed 000): render ->
perception -> online Jacobian (:mod:`kpwork.control`) -> joint velocities through a
first-order joint servo."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .. import control as ctl
from .. import kinematics as kin
from ..camera import Camera
from .perception import Perception, _Timer

# ----------------------------------------------------------------------------- visual servoing


@dataclass
class VSConfig:
    """Visual-servoing loop settings (rates in Hz, times in s, angles in rad)."""

    gain: float = 0.5  # 1/s
    rate_hz: float = 10.0
    horizon_s: float = 15.0
    dq_max: float = 0.5  # rad/s
    joint_tau_s: float = 0.15  # first-order joint velocity servo
    explore_rad: float = 0.08
    estimator: str = "broyden"
    forgetting: float = 0.95
    # the secant is taken over at least this joint motion: over one 0.1 s step the feature
    # change is mostly pixel noise, so updates use the motion since the last update
    update_step_rad: float = 0.1
    success_px: float = 3.0  # RMS true feature error at the end
    substeps: int = 5
    # frames averaged (per keypoint, ignoring misses) whenever the robot rests: the reference
    # image, the start and each exploratory motion. Pixel noise that changes from frame to
    # frame shrinks by sqrt(rest_frames); a detector's error on a static frame does not.
    rest_frames: int = 10


@dataclass
class VSRun:
    """One servoing run; arrays over the T control steps after exploration."""

    t_s: np.ndarray  # (T,)
    q: np.ndarray  # (T, n) rad
    s_true: np.ndarray  # (T, K, 2) px, true keypoints
    s_meas: np.ndarray  # (T, K, 2) px, perceived
    s_ref: np.ndarray  # (K, 2) px, true keypoints at the reference
    y: np.ndarray  # (T,) system response: progress along the initial error, 0 -> 1
    y_ee: np.ndarray  # (T,) the same for the end-effector keypoint alone
    err_norm_px: np.ndarray  # (T,) |s_true - s_ref|
    metrics: dict = field(default_factory=dict)
    # wall time of render + perceive + estimate + control over the servo loop's frames (the
    # rests before it, several readings of one render, are not timed)
    loop_s: float = 0.0
    frames: int = 0


def _progress(e: np.ndarray, e0: np.ndarray) -> np.ndarray:
    """Projection of the error's decrease on the initial error: 0 at start, 1 at the goal,
    above 1 past it (overshoot). e: (T, m), e0: (m,)."""
    return (e0 - e) @ e0 / (e0 @ e0)


def vs_run(
    model: kin.ProjectionModel,
    q0: np.ndarray,
    q_ref: np.ndarray,
    cfg: VSConfig,
    perception: Perception,
    renderer=None,
    camera: Camera | None = None,
) -> VSRun:
    """Servo from ``q0`` to the features seen at ``q_ref``; the robot model is used only to
    move and to score the robot (ground truth), never by the controller.

    model : true projection of the keypoints (camera, T_cam_base, chain).
    renderer : a :class:`kpwork.render.PairRenderer` (frames rendered markerless through
        ``camera`` whenever the perception needs an image), or None.
    """
    dt = 1.0 / cfg.rate_hz
    timer = _Timer()  # the servo loop's frames: render + perceive + estimate + control

    def render(q):
        if renderer is None:
            return None
        renderer.pose(q, markers=False)
        return renderer.render(camera).rgb

    def measure(q):
        t0 = time.perf_counter()
        uv, vis = perception(render(q), model(q)[0])
        timer.s += time.perf_counter() - t0
        timer.n += 1
        return np.where(vis[:, None], uv, np.nan)

    def at_rest(q):  # per keypoint the mean of the frames that found it, NaN if none did
        # the robot stands still: one render serves every frame (the perception's own noise,
        # drawn per frame, is what differs between them)
        rgb, uv_true = render(q), model(q)[0]
        n = max(1, cfg.rest_frames)
        reads = (
            perception.frames(rgb, uv_true, n)
            if hasattr(perception, "frames")
            else [perception(rgb, uv_true) for _ in range(n)]
        )
        frames = np.array([np.where(vis[:, None], uv, np.nan) for uv, vis in reads])
        found = np.isfinite(frames)
        n = found.sum(axis=0)
        return np.where(n > 0, np.where(found, frames, 0.0).sum(axis=0) / np.maximum(n, 1), np.nan)

    s_star = at_rest(q_ref).ravel()  # the reference image's keypoints
    s0 = at_rest(q0).ravel()
    moved = []
    for j in range(len(q0)):  # small exploratory motions, one joint at a time
        dq = np.zeros_like(q0)
        dq[j] = cfg.explore_rad
        moved.append(at_rest(q0 + dq).ravel())
    est = ctl.make_estimator(
        cfg.estimator,
        ctl.exploratory_jacobian(s0, moved, cfg.explore_rad),
        cfg.forgetting,
        min_step_rad=0.0,
    )
    # rows of a keypoint missed at the start or in an exploratory motion stay NaN: that
    # keypoint is not servoed on, the others are (a NaN there is no blown-up estimate)
    known = np.isfinite(est.J).all(axis=1)
    n_steps = int(round(cfg.horizon_s * cfg.rate_hz)) + 1
    q, qd = q0.astype(float).copy(), np.zeros_like(q0, dtype=float)
    Q, S, M = [], [], []
    s_a, q_a = s0, q.copy()  # anchor of the next secant
    stopped = False  # a safety stop: the estimate blew up (wild measurements); the run fails
    for k in range(n_steps):
        s = s0 if k == 0 else measure(q).ravel()
        t0 = time.perf_counter()
        if not stopped and np.linalg.norm(q - q_a) >= cfg.update_step_rad:
            est.update(q - q_a, s - s_a)
            s_a, q_a = s, q.copy()
        stopped = stopped or not np.all(np.isfinite(est.J[known])) or not np.all(np.isfinite(q))
        e = s - s_star
        ok = np.isfinite(e) & known
        cmd = (
            ctl.ibvs_velocity(est.J[ok], e[ok], cfg.gain, cfg.dq_max)
            if ok.sum() >= len(q) and not stopped
            else np.zeros_like(q)
        )
        timer.s += time.perf_counter() - t0
        Q.append(q.copy())
        S.append(model(q)[0])
        M.append(s.reshape(-1, 2))
        h = dt / cfg.substeps
        for _ in range(cfg.substeps):  # joint velocity servo: first-order lag
            qd += (cmd - qd) * (h / cfg.joint_tau_s)
            q = q + qd * h
    t = np.arange(n_steps) * dt
    s_true = np.array(S)
    s_ref = model(q_ref)[0]
    e = (s_true - s_ref).reshape(n_steps, -1)
    e_ee = s_true[:, -1] - s_ref[-1]
    run = VSRun(
        t,
        np.array(Q),
        s_true,
        np.array(M),
        s_ref,
        _progress(e, e[0]),
        _progress(e_ee, e_ee[0]),
        np.linalg.norm(e, axis=1),
        loop_s=timer.s,
        frames=timer.n,
    )
    m = ctl.step_metrics(t, run.y, yfinal=1.0)  # progress signals: 0 at the start, 1 at the goal
    m_ee = ctl.step_metrics(t, run.y_ee, yfinal=1.0)
    tail = t >= t[-1] - 1.0
    rms_end = float(np.sqrt(np.mean((s_true[tail] - s_ref) ** 2)))
    run.metrics = {
        **m,
        **{f"ee_{k}": v for k, v in m_ee.items()},
        "final_rms_px": rms_end,
        # success is the accuracy reached (true features, last second); settling in
        # the 2 % band is reported apart: for a small step that band lies below the
        # jitter pixel noise induces through the loop (notebook 07)
        "success": bool(rms_end <= cfg.success_px),
        "settled_2pct": bool(np.isfinite(m["settling_s"])),
        "safety_stop": stopped,
        "initial_err_px": float(run.err_norm_px[0]),
    }
    return run


def vs_targets(
    checker, spec, n: int, offset_rad: float, rng: np.random.Generator, max_tries: int = 10000
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` (q0, q_ref) pairs, both valid (``checker.ok``) and inside the spec's
    ``sample_range``, q0 within ``offset_rad`` of q_ref per joint (uniform on the part of that
    interval inside the range) and at least half of it in norm.

    Both ends stay inside ``sample_range``: it lies within the joint limits, and it is the
    range the detectors were trained on. (Before this, q0 was q_ref plus an unclipped offset:
    18 of the default profile's 20 excavator starts lay outside it, one 31 deg beyond the
    boom's joint limit, where the detector had never seen the robot.)
    """
    lo, hi = spec.sample_range[:, 0], spec.sample_range[:, 1]
    out = []
    for _ in range(max_tries):
        q_ref = spec.sample_q(rng, 1)[0]
        q0 = rng.uniform(np.maximum(lo, q_ref - offset_rad), np.minimum(hi, q_ref + offset_rad))
        if np.linalg.norm(q0 - q_ref) < offset_rad / 2:
            continue
        if checker.ok(q_ref) and checker.ok(q0):
            out.append((q0, q_ref))
            if len(out) == n:
                return out
    raise RuntimeError(f"only {len(out)} of {n} valid servoing targets in {max_tries} tries")


def tune_gain(model, pairs, gains, cfg: VSConfig, max_overshoot_pct: float = 5.0):
    """Seed 000's tuning rule on ground-truth features: the gain with the lowest mean rise time
    whose overshoot stays within ``max_overshoot_pct`` on every tuning pair. Returns (gain,
    table rows)."""
    gt = Perception(None, 0.0, 0.0, np.random.default_rng(0))
    rows, best = [], None
    for g in gains:
        c = VSConfig(**{**cfg.__dict__, "gain": float(g)})
        ms = [vs_run(model, q0, qr, c, gt).metrics for q0, qr in pairs]
        row = {
            "gain": float(g),
            "rise_s": np.mean([m["rise_s"] for m in ms]),
            "overshoot_pct_max": max(m["overshoot_pct"] for m in ms),
            "success_rate": np.mean([m["success"] for m in ms]),
        }
        rows.append(row)
        if (
            row["overshoot_pct_max"] <= max_overshoot_pct
            and row["success_rate"] == 1.0
            and (best is None or row["rise_s"] < best["rise_s"])
        ):
            best = row
    if best is None:
        raise RuntimeError(f"no gain in {list(gains)} keeps overshoot <= {max_overshoot_pct}%")
    return best["gain"], rows
