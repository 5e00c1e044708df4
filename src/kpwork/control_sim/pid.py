"""The excavator's joint PID (seed 002 ch. 5): PWM -> saturation, deadband, backlash -> joint
angles; render -> perception -> ``kpwork.pose.joint_angles`` delivered ``latency_s`` later ->
Butterworth (eq. 5.2) -> PID + Algorithm 2, or the Smith predictor."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy import signal

from .. import control as ctl
from .. import kinematics as kin
from .. import pose
from ..camera import Camera
from .perception import Perception, _Timer

# ----------------------------------------------------------------------------- excavator PID


@dataclass
class PIDConfig:
    """Excavator loop settings (seed 002 ch. 5 where it says; the plant is our assumption)."""

    # the switches of features a study turns on in its params, off by default here (the
    # params' config binding test accepts these defaults; kpwork.params.build)
    NEUTRAL: ClassVar[dict] = {
        "limit_margin_rad": math.inf,
        "stale_stop_s": 0.0,
        "la_resume_z": 0.0,
        "la_abandon_past": False,
        "la_filter_cutoff_hz": 0.0,
        "la_dead_reckon": False,
    }

    kp: tuple = (180.0, 180.0, 180.0, 180.0)  # PWM per gain_unit of error
    ki: tuple = (0.5, 0.5, 0.5, 0.8)  # PWM per (gain_unit s)
    kd: tuple = (2.0, 2.0, 2.0, 2.0)  # PWM per (gain_unit / s)
    # the unit of the error the thesis's gains act on: "deg" (our reading of seed 002, see
    # notebook 07) or "rad"; angles stay in rad inside, the gains are converted once
    gain_unit: str = "deg"
    pwm_limit: float = 200.0
    tol_rad: float = 0.05  # Algorithm 2's epsilon_tol
    latency_s: float = 1.33
    fs_hz: float = 5.0  # estimates (and controller) per second
    plant_hz: float = 50.0
    filter_order: int = 2
    filter_cutoff_hz: float = 0.7
    motor_rate_per_pwm: float = 0.0019048  # rad/s per PWM above the deadband
    motor_deadband_pwm: float = 45.0  # the motors' true friction threshold
    backlash_rad: float = 0.01
    horizon_s: float = 30.0
    # a tracking solve beyond the joint limits by more than this is refused (solved again
    # without its worst keypoint, or the last estimate kept: pose.track_joint_angles)
    limit_margin_rad: float = np.inf
    # a stale estimate must not drive the robot: once this long (s) of delivered estimates
    # came from frames whose solve failed (raised, or was refused and the last estimate kept),
    # both variants send zero PWM until a fresh one arrives (0: off, the thesis's loop)
    stale_stop_s: float = 0.0
    # the latency-aware variant
    model_rate_rel_err: float = 0.1  # its motor model's gain error
    la_tol_rad: float = 0.01
    la_deadband_pwm: float = 45.0
    # stop hysteresis of the latency-aware variant: a joint that reached la_tol_rad is held
    # until the mean of its error over la_resume_window_s exceeds la_resume_rad, the window
    # taken from estimates made after the stop (the latency and the filter's delay later):
    # a single noisy estimate does not restart it, nor do the estimates still in flight
    la_resume_rad: float = 0.02
    # ... and a joint is corrected only by a mean error beyond la_resume_z standard deviations
    # of its estimate (the solve's covariance under the perception's error model; 0: off):
    # a correction smaller than the estimate's own error chases the detector, not the joint
    la_resume_z: float = 0.0
    la_resume_window_s: float = 4.0
    la_filter_cutoff_hz: float = 0.0  # its own measurement filter; 0: the thesis's
    # a correction runs open loop on the motor model, by a mean judged on one window; it is
    # abandoned (the joint held, and judged again) once the Smith-predictor estimate, on frames
    # taken after it began, puts the joint past the reference by more than the correction's
    # gate: the window may have been biased by a link moving beside it (notebook 07, section 2)
    la_abandon_past: bool = False
    # a joint whose visible keypoints leave it no redundancy (fewer than one equation more
    # than the joints it shares them with: two-link IK has two branches of equal residual) gets
    # no estimate from the frame; the latency-aware variant advances its last estimate by the
    # motor model's motion since the previous frame instead (``ambiguous_joints``)
    la_dead_reckon: bool = False
    # outcome
    # the end-effector point in the frame of the last keypoint (the bucket's marker): seed
    # 002's "end effector" is the bucket; (0, 0, 0) scores the marker's centre itself
    ee_offset_m: tuple = (0.0, 0.0, 0.0)
    success_ee_cm: float = 2.0
    stationary_deg: float = 0.5
    hold_s: float = 5.0


@dataclass
class PIDRun:
    t_s: np.ndarray  # (T,) plant time
    theta: np.ndarray  # (T, n) true joint angles, rad
    t_meas_s: np.ndarray  # (M,) times the controller used a measurement
    meas: np.ndarray  # (M, n) filtered (delayed) measurement the controller saw
    pwm: np.ndarray  # (M, n)
    ref: np.ndarray  # (n,)
    metrics: dict = field(default_factory=dict)
    loop_s: float = 0.0
    frames: int = 0


def _filter(cfg: PIDConfig, variant: str):
    """The measurement filter's (b, a): the thesis's Butterworth, or for the latency-aware
    variant its own cutoff (``la_filter_cutoff_hz``; 0 keeps the thesis's): the Smith
    predictor compensates the filter's delay, so a lower cutoff buys less noise."""
    fc = (
        cfg.la_filter_cutoff_hz
        if variant == "smith" and cfg.la_filter_cutoff_hz > 0
        else cfg.filter_cutoff_hz
    )
    return signal.butter(cfg.filter_order, fc, fs=cfg.fs_hz)


def _filter_delay_ticks(b, a) -> int:
    """Controller ticks until a filter's step response first reaches 90 %."""
    step = signal.lfilter(b, a, np.ones(2000))
    return int(np.argmax(step >= 0.9))


def ambiguous_joints(chain: kin.PoeChain, visible: np.ndarray) -> np.ndarray:
    """(n,) joints a frame's visible keypoints do not pin down to one branch.

    The visible keypoints moved by joint j (``last_joint`` at least j) give two equations
    each for the joints j..m they depend on (m their largest ``last_joint``); with none, the
    joints from j on are unobserved. With no more equations than unknowns the suffix
    is solved exactly or not at all, and an exact two-link solve has two mirror branches of
    the same residual (elbow up and down); a tracking solve then keeps whichever branch its
    warm start was near, and follows the mirror of the true motion once it has slipped into
    it (notebook 07's excavator, the stick's keypoint missed: the bucket estimate rose while
    the bucket fell). Every joint of such a suffix is ambiguous."""
    vis = np.asarray(visible, bool)
    n = chain.dof
    out = np.zeros(n, dtype=bool)
    for j in range(n):
        seen = vis & (chain.last_joint >= j)
        if not seen.any():  # nothing moves with joints j.. at all
            out[j:] = True
            break
        last = int(chain.last_joint[seen].max())  # the joints j..last those keypoints fix
        if 2 * int(seen.sum()) <= last - j + 1:
            out[j : last + 1] = True
    return out


def _time_to_steady(t: np.ndarray, x: np.ndarray, band: float) -> float:
    """First time after which every column of x (T, n) stays within ``band`` of its final
    value."""
    out = np.abs(x - x[-1]) > band
    bad = np.nonzero(out.any(axis=1))[0]
    return (
        float(t[bad[-1] + 1])
        if len(bad) and bad[-1] + 1 < len(t)
        else (float(t[0]) if not len(bad) else float("nan"))
    )


def pid_run(
    model_true: kin.ProjectionModel,
    model_cal: kin.ProjectionModel,
    q0: np.ndarray,
    q_ref: np.ndarray,
    cfg: PIDConfig,
    variant: str,
    perception: Perception,
    renderer=None,
    camera: Camera | None = None,
    error_model: pose.LinkErrorModel | None = None,
) -> PIDRun:
    """One point-to-point move of the excavator under vision feedback.

    variant : ``"paper"`` (simple-pid + Algorithm 2 on the delayed filtered estimate) or
        ``"smith"`` (the same PID on a Smith-predictor estimate, deadband inverted
        continuously, a finer stop tolerance).
    model_true / model_cal : projection with the true camera (renders, ground truth) and with
        the calibrated one (what ``joint_angles`` is given).
    error_model : the perception's keypoint errors along and across each link; the joint
        solve then weights each keypoint by them, and gives the covariance that
        ``la_resume_z`` reads. None: every keypoint weighs 1 px in both directions.
    """
    if variant not in ("paper", "smith"):
        raise ValueError(f"unknown PID variant {variant!r}; choose 'paper' or 'smith'")
    n = len(q0)
    dt_p, dt_c = 1.0 / cfg.plant_hz, 1.0 / cfg.fs_hz
    per = int(round(cfg.plant_hz / cfg.fs_hz))
    # an estimate arrives latency_s after its frame (seed 002 §5.5.1), on the first plant tick
    # at or after that time (1.34 s for 1.33 s at 50 Hz), never earlier
    lat_steps = int(np.ceil(cfg.latency_s * cfg.plant_hz - 1e-9))
    motor = ctl.MotorModel(cfg.motor_rate_per_pwm, cfg.motor_deadband_pwm, 255.0)
    back = ctl.Backlash(cfg.backlash_rad, q0)
    if cfg.gain_unit not in ("deg", "rad"):
        raise ValueError(f"unknown PID gain unit {cfg.gain_unit!r}; choose 'deg' or 'rad'")
    per_rad = np.degrees(1.0) if cfg.gain_unit == "deg" else 1.0  # error units per rad
    kp_rad = np.multiply(cfg.kp, per_rad)
    pid = ctl.JointPID(
        kp_rad, np.multiply(cfg.ki, per_rad), np.multiply(cfg.kd, per_rad), cfg.pwm_limit
    )
    b, a = _filter(cfg, variant)
    zi = signal.lfilter_zi(b, a)[:, None] * q0[None, :]
    smith = None
    # latency-aware variant: joints stopped at the reference, the tick each stopped at, and
    # the errors since; a stopped joint is judged again only on estimates taken after the
    # stop reached them (latency plus the filter's delay), averaged over the window
    held = np.zeros(n, dtype=bool)
    held_at = np.zeros(n, dtype=int)
    goal = np.full(n, np.nan)  # a correction's end in the model's angles (rad), or nan
    corr_at = np.zeros(n, dtype=int)  # the tick each correction began
    errs: list[np.ndarray] = []
    sds: list[np.ndarray] = []  # each error's standard deviation under error_model (0: none)
    win = max(1, int(round(cfg.la_resume_window_s * cfg.fs_hz)))
    blind = int(round(cfg.latency_s * cfg.fs_hz)) + _filter_delay_ticks(b, a)
    if variant == "smith":
        believed = ctl.MotorModel(
            cfg.motor_rate_per_pwm * (1 + cfg.model_rate_rel_err), cfg.la_deadband_pwm, 255.0
        )
        smith = ctl.SmithPredictor(believed, q0, int(round(cfg.latency_s * cfg.fs_hz)), b, a)
        m_frame = smith.m.copy()  # the model's angles at the previous frame
    timer = _Timer()
    motor_q, q = q0.astype(float).copy(), q0.astype(float).copy()
    prev_est = q0.astype(float).copy()  # the estimator starts from a known home
    prev_sd = np.zeros(n)  # its standard deviation (rad) under error_model; 0 without one
    pending: list[tuple[int, np.ndarray, np.ndarray, bool]] = []
    latest, latest_sd = q0.astype(float).copy(), np.zeros(n)
    stale_ticks = int(round(cfg.stale_stop_s * cfg.fs_hz))  # 0: the stop is off
    stale_run = 0  # delivered estimates in a row whose frame gave no fresh solve
    blind_ticks = 0  # controller ticks stopped for it
    pwm = np.zeros(n)
    n_steps = int(round(cfg.horizon_s * cfg.plant_hz)) + 1
    T, Tm, Mm, Pw = [], [], [], []
    last_q = last_rgb = None  # the last frame rendered and the angles it shows
    timed = True
    for k in range(n_steps):
        if k % per == 0:  # a camera frame: estimate now, deliver after the latency
            t0 = time.perf_counter()
            rgb, timed = None, True
            if renderer is not None:
                if last_q is not None and np.array_equal(q, last_q):
                    # the arm has not moved since the last frame: the same render (the
                    # perception's noise still differs); such a frame is not timed, so the
                    # loop rate stays that of frames rendered (render + perceive + solve +
                    # control)
                    rgb, timed = last_rgb, False
                else:
                    renderer.pose(q, markers=False)
                    rgb = renderer.render(camera).rgb
                    last_q, last_rgb = q.copy(), rgb
            uv, vis = perception(rgb, model_true(q)[0])
            W = None if error_model is None else error_model.sqrt_info(model_cal, prev_est)
            try:
                sol = pose.track_joint_angles(
                    uv, vis, model_cal, prev_est, limit_margin_rad=cfg.limit_margin_rad, sqrt_info=W
                )
            except pose.PoseError:
                sol = None
            if sol is not None:  # otherwise keep the last estimate
                theta, sd = sol.theta, np.sqrt(np.diag(sol.cov)) if W is not None else np.zeros(n)
                if smith is not None and cfg.la_dead_reckon:
                    amb = ambiguous_joints(model_cal.chain, vis)
                    # the last estimate moved as the model says the joint moved; its sd
                    # infinite: a correction is never judged on it
                    theta = np.where(amb, prev_est + smith.m - m_frame, theta)
                    sd = np.where(amb, np.inf, sd)
                prev_est, prev_sd = theta, sd
            if smith is not None:
                m_frame = smith.m.copy()
            pending.append((k + lat_steps, prev_est.copy(), prev_sd.copy(), sol is not None))
            if timed:
                timer.s += time.perf_counter() - t0
                timer.n += 1
        while pending and pending[0][0] <= k:
            _, latest, latest_sd, fresh = pending.pop(0)
            stale_run = 0 if fresh else stale_run + 1
        if k % per == 0:  # controller tick on the newest delivered estimate
            t0 = time.perf_counter()
            yf, zi = signal.lfilter(b, a, latest[None, :], axis=0, zi=zi)
            y = yf[0]
            if stale_ticks and stale_run >= stale_ticks:  # blind: stop, wait for a fresh one
                pwm = np.zeros(n)
                blind_ticks += 1
                if smith is not None:
                    smith.predict(y)  # its filter stays in step with the measurement's
                    smith.advance(pwm, dt_c)
            elif smith is None:
                u = pid(q_ref, y, dt_c)
                pwm = ctl.algorithm2(u, q_ref - y, cfg.tol_rad)
            else:
                y_hat = smith.predict(y)
                u = pid(q_ref, y_hat, dt_c)
                e = q_ref - y_hat
                c = len(errs)
                errs.append(e)
                sds.append(latest_sd)
                stop = ~held & ~np.isfinite(goal) & (np.abs(e) <= cfg.la_tol_rad)
                held_at[stop], held = c, held | stop
                seen = held & (c - held_at >= blind + win - 1)  # a full window since the stop
                if seen.any():  # correct by the averaged error, on the model, open loop
                    # precision-weighted: an estimate the keypoints barely determined (a
                    # link's keypoint dropped) hardly counts; its typical sd (not shrunk by
                    # the window's length: a detector's errors at one pose are not
                    # independent from frame to frame) gates the correction
                    w = 1.0 / np.maximum(np.array(sds[-win:]), 1e-12) ** 2
                    with np.errstate(invalid="ignore", divide="ignore"):
                        e_mean = (w * np.array(errs[-win:])).sum(axis=0) / w.sum(axis=0)
                        sd_win = np.sqrt(len(w) / w.sum(axis=0))
                        go = seen & (
                            np.abs(e_mean) > np.maximum(cfg.la_resume_rad, cfg.la_resume_z * sd_win)
                        )
                    goal[go], held = smith.m[go] + e_mean[go], held & ~go
                    corr_at[go] = c
                if cfg.la_abandon_past:  # fresh estimates since it began say it went past
                    gate = np.maximum(cfg.la_resume_rad, cfg.la_resume_z * latest_sd)
                    toward = np.sign(goal - smith.m)  # the correction's way; nan where none
                    past = np.isfinite(goal) & (c - corr_at >= blind) & (toward * e < -gate)
                    held_at[past], held, goal[past] = c, held | past, np.nan
                d = goal - smith.m  # nan where not correcting
                there = np.isfinite(d) & (np.abs(d) <= 0.1 * cfg.la_tol_rad)
                held_at[there], held, goal[there] = c, held | there, np.nan
                u = np.where(np.isfinite(goal), kp_rad * np.nan_to_num(d), u)
                pwm = np.where(
                    held,
                    0.0,
                    np.clip(
                        np.sign(u) * (cfg.la_deadband_pwm + np.abs(u)),
                        -cfg.pwm_limit,
                        cfg.pwm_limit,
                    ),
                )
                smith.advance(pwm, dt_c)
            if timed:
                timer.s += time.perf_counter() - t0
            Tm.append(k * dt_p)
            Mm.append(y.copy())
            Pw.append(pwm.copy())
        motor_q = motor_q + motor.rate(pwm) * dt_p
        q = back(motor_q)
        T.append(q.copy())
    t = np.arange(n_steps) * dt_p
    theta = np.array(T)
    run = PIDRun(
        t, theta, np.array(Tm), np.array(Mm), np.array(Pw), q_ref, loop_s=timer.s, frames=timer.n
    )
    ee, ee_ref = (
        end_effector(model_true.chain, theta[-1], cfg.ee_offset_m),
        end_effector(model_true.chain, q_ref, cfg.ee_offset_m),
    )
    tail = t >= t[-1] - cfg.hold_s
    swing = np.degrees(np.ptp(theta[tail], axis=0)).max()
    ee_err_cm = 100 * float(np.linalg.norm(ee - ee_ref))
    # seed 002 Table 5.1's steady-state errors per joint: the true angle (its |theta_gt -
    # theta_r|) and the measurement the controller saw last (|theta_m - theta_r|)
    err_gt = np.degrees(np.abs(theta[-1] - q_ref))
    err_meas = np.degrees(np.abs(run.meas[-1] - q_ref))
    run.metrics = {
        **{f"err_gt_deg_j{j + 1}": float(err_gt[j]) for j in range(n)},
        **{f"err_meas_deg_j{j + 1}": float(err_meas[j]) for j in range(n)},
        "ee_err_cm": ee_err_cm,
        "joint_err_deg_mean": float(np.degrees(np.abs(theta[-1] - q_ref)).mean()),
        "joint_err_deg_max": float(np.degrees(np.abs(theta[-1] - q_ref)).max()),
        "tail_swing_deg": float(swing),
        "time_to_steady_s": _time_to_steady(t, theta, np.radians(cfg.stationary_deg)),
        "blind_stop_s": blind_ticks * dt_c,
        "success": bool(ee_err_cm <= cfg.success_ee_cm and swing <= cfg.stationary_deg),
    }
    return run


def end_effector(chain: kin.PoeChain, theta: np.ndarray, offset_m=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(3,) base-frame position of the point ``offset_m`` in the last keypoint's frame."""
    T = kin.fk(chain, theta)[-1]
    return T[:3, :3] @ np.asarray(offset_m, dtype=float) + T[:3, 3]
