"""The three closed loops of notebook 07, simulated with rendered frames in the loop.

* :func:`vs_run`: uncalibrated IBVS of the planar Panda (seed 000): render -> perception ->
  online Jacobian (:mod:`kpwork.control`) -> joint velocities through a first-order joint
  servo.
* :func:`pid_run`: the excavator's joint PID (seed 002 ch. 5): PWM -> saturation, deadband,
  backlash -> joint angles; render -> perception -> ``kpwork.pose.joint_angles`` delivered
  ``latency_s`` later -> Butterworth (eq. 5.2) -> PID + Algorithm 2, or the Smith predictor.
* :func:`dock_run`: a differential-drive base docking on seed 004's board with the polar
  controller, its pose from the recommended PnP estimator on the twelve logo corners of each
  rendered frame, or from the paper's box-corner pipeline; odometry bridges vision frames.

Perception is pluggable (:class:`Perception`): the trained detector when its checkpoint exists,
otherwise the true keypoints projected through the camera plus Gaussian pixel noise.
"""

from __future__ import annotations

import copy
import functools
import math
import os
import time
from dataclasses import dataclass, field

import cv2
import numpy as np
import pybullet as pb
from scipy import signal

from . import control as ctl
from . import docking as dk
from . import geometry as geo
from . import kinematics as kin
from . import pnp, pose
from .camera import Camera
from .fileio import resolve
from .render import Frame

# ----------------------------------------------------------------------------- perception


class Perception:
    """Keypoints of a rendered frame: the trained detector, or projected truth plus noise.

    ``detector_path``: checkpoint of ``kpwork.detector.Detector`` (used when the file exists
    and the module imports); otherwise ``kind == "projected_noise"``: the true keypoints
    (K, 2) plus i.i.d. Gaussian noise of ``noise_px``. ``noise_px == 0`` without a detector
    gives ``kind == "ground_truth"``. ``why`` says which was used and why. ``passes``:
    ``"checkpoint"`` runs the detector's own pass schedule, ``"no_wide"`` skips a hole-mode
    detector's wide stage, ``"coarse_only"`` runs the coarse net alone.

    ``image_noise_dn``: the camera's sensor noise, i.i.d. Gaussian of this standard deviation
    (8-bit levels) added to every frame the detector reads, drawn from ``rng``. A rendered
    frame is otherwise the same at the same pose, and so is every detection of it: without
    the noise, frames averaged at rest are one frame, and runs repeated from one start are
    one run.

    ``robot``: the robot the detector must have been trained for, checked when it is loaded
    (``DetectorError`` naming the checkpoint when it records another); the studies that use
    a perception check it for their robot too (:meth:`require_robot`).
    """

    def __init__(self, detector_path: str | None, noise_px: float, min_score: float,
                 rng: np.random.Generator, passes: str = "checkpoint",
                 image_noise_dn: float = 0.0, robot: str | None = None) -> None:
        if not image_noise_dn >= 0.0:
            raise ValueError(f"image_noise_dn must be >= 0, got {image_noise_dn!r}")
        self.noise_px, self.min_score, self.rng = noise_px, min_score, rng
        self.image_noise_dn = float(image_noise_dn)
        self.detector = None
        path = resolve(detector_path) if detector_path else None
        if path is not None and path.exists():
            try:
                from . import detector  # noqa: F401  (issue 5; absent on branches without it)
            except ImportError as err:
                self.why = f"checkpoint {path} exists but kpwork.detector is missing ({err})"
            else:
                self.detector = _load_detector(str(path), passes, robot)
                self.why = f"trained detector {path}, passes: {passes}"
        else:
            self.why = f"no detector checkpoint at {path}"
        if self.detector is not None:
            self.kind = "detector"
            if self.image_noise_dn > 0:
                self.why += f"; camera noise {self.image_noise_dn:g} DN per pixel"
        elif noise_px > 0:
            self.kind = "projected_noise"
            self.why += f"; true keypoints projected through the camera + {noise_px:g} px noise"
        else:
            self.kind = "ground_truth"
            self.why += "; true keypoints projected through the camera, no noise"
        # how to rebuild it in another process (the detector is loaded there, not pickled)
        self._recipe = (None if path is None else str(path), passes, robot)

    @property
    def needs_image(self) -> bool:
        return self.detector is not None

    def require_robot(self, robot: str, what: str = "") -> None:
        """Refuse a detector trained for another robot than ``robot`` (``DetectorError``
        naming the checkpoint, both robots and ``what`` the perception is for). A perception
        without a detector, or a checkpoint that records no robot, passes."""
        if self.detector is None:
            return
        from .detector import DetectorError
        from .torchkit import check_robot

        try:
            check_robot(self._recipe[0] or "the detector",
                        getattr(self.detector, "meta", None), robot, DetectorError)
        except DetectorError as e:
            raise DetectorError(f"{e}{f' ({what})' if what else ''}") from None

    def for_move(self, key: tuple[int, ...]) -> Perception:
        """The same perception with a random stream of its own for one move: spawned from
        the seed sequence of the generator it was made with and ``key`` (non-negative
        integers), whatever that generator has drawn since. A move's noise then depends on
        the seed and the key alone, not on the moves before it nor on which process runs it.
        The detector is shared."""
        out = copy.copy(self)
        out.rng = spawn_rng(self.rng, key)
        return out

    def __getstate__(self) -> dict:
        if self.detector is not None and self._recipe[0] is None:
            raise TypeError("a perception whose detector was not loaded from a checkpoint "
                            "cannot be pickled (a worker reloads the detector from its file)")
        state = dict(self.__dict__)
        state["detector"] = None  # reloaded from its checkpoint by __setstate__
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if state.get("kind") == "detector":
            self.detector = _load_detector(*state["_recipe"])

    def frames(self, rgb: np.ndarray | None, uv_true: np.ndarray, n: int
               ) -> list[tuple[np.ndarray, np.ndarray]]:
        """``n`` readings of one frame, as ``n`` calls of the perception would give them
        (the same draws in the same order): with a detector, the ``n`` noisy copies of the
        frame go through it as one batch (``predict_batch``; the same numbers as one at a
        time, tests/test_control_study.py)."""
        if self.detector is None or type(self).__call__ is not Perception.__call__:
            return [self(rgb, uv_true) for _ in range(n)]
        imgs = [add_sensor_noise(rgb, self.image_noise_dn, self.rng)
                if self.image_noise_dn > 0 else rgb for _ in range(n)]
        out = np.asarray(self.detector.predict_batch(imgs))  # (n, K, 3)
        return [(o[:, :2].astype(float), o[:, 2] >= self.min_score) for o in out]

    def __call__(self, rgb: np.ndarray | None, uv_true: np.ndarray) -> tuple[np.ndarray,
                                                                              np.ndarray]:
        """(K, 2) keypoints (px) and (K,) visibility for one frame."""
        if self.detector is not None:
            if self.image_noise_dn > 0:
                rgb = add_sensor_noise(rgb, self.image_noise_dn, self.rng)
            out = np.asarray(self.detector.predict(rgb))  # (K, 3) x, y, score
            return out[:, :2].astype(float), out[:, 2] >= self.min_score
        uv = np.array(uv_true, dtype=float)
        if self.noise_px > 0:
            uv = uv + self.rng.normal(0.0, self.noise_px, uv.shape)
        return uv, np.isfinite(uv).all(axis=1)


def spawn_rng(rng: np.random.Generator, key: tuple[int, ...]) -> np.random.Generator:
    """A generator of its own for ``key`` (non-negative integers): the child of ``rng``'s seed
    sequence at ``key`` (``SeedSequence(entropy, spawn_key=...)``, as ``SeedSequence.spawn``
    makes them), whatever ``rng`` has drawn so far."""
    ss = rng.bit_generator.seed_seq
    return np.random.default_rng(np.random.SeedSequence(
        ss.entropy, spawn_key=tuple(ss.spawn_key) + tuple(int(k) for k in key)))


def _load_detector(path: str, passes: str, robot: str | None = None):
    """A detector checkpoint (``robot``'s, when given), loaded once per process and file
    version (a perception unpickled in a worker loads it there; one checkpoint serves every
    perception)."""
    st = os.stat(path)
    return _load_detector_at(path, passes, robot, (st.st_mtime_ns, st.st_size))


@functools.lru_cache(maxsize=4)
def _load_detector_at(path: str, passes: str, robot: str | None, stamp: tuple):
    from .detector import load_with_passes

    return load_with_passes(path, passes, robot=robot)


def add_sensor_noise(rgb: np.ndarray, sigma_dn: float, rng: np.random.Generator) -> np.ndarray:
    """An 8-bit frame plus i.i.d. Gaussian noise of ``sigma_dn`` levels, rounded and clipped.

    A pixel's rounded noise is an integer offset k with probability
    ``Phi((k + 1/2) / sigma) - Phi((k - 1/2) / sigma)``; it is drawn by table from one 16-bit
    uniform per pixel (each probability to 2^-16, :func:`_noise_table`), which is 4 times
    faster than rounding a float normal draw (3.8 against 14.6 ms a 640x480 frame): the noise
    was a quarter of a servo frame's time, more than the detector.
    """
    table = _noise_table(float(sigma_dn))
    u = np.frombuffer(rng.bytes(2 * np.size(rgb)), dtype="<u2")
    noisy = table[u].reshape(np.shape(rgb))
    noisy += np.asarray(rgb, dtype=np.uint8)
    np.clip(noisy, 0, 255, out=noisy)
    return noisy.astype(np.uint8)


@functools.lru_cache(maxsize=8)
def _noise_table(sigma_dn: float) -> np.ndarray:
    """(65536,) int16: the offset of each 16-bit uniform draw, so that offset k comes up with
    the probability of a N(0, sigma) draw rounding to k, to the nearest 2^-16 (the cumulative
    probabilities rounded; none is more than 2^-16 off, offsets beyond about 4.3 sigma, which
    a draw reaches once in 60,000, never come up)."""
    if not sigma_dn > 0:
        raise ValueError(f"sensor noise needs sigma_dn > 0, got {sigma_dn!r}")
    from scipy.special import ndtr

    k = np.arange(-int(np.ceil(8 * sigma_dn)) - 1, int(np.ceil(8 * sigma_dn)) + 2)
    ends = np.rint(ndtr((k + 0.5) / sigma_dn) * 65536).astype(np.int64)
    ends[-1] = 65536
    return np.repeat(k, np.diff(ends, prepend=0)).astype(np.int16)


class _Timer:
    def __init__(self) -> None:
        self.s, self.n = 0.0, 0

    @property
    def hz(self) -> float:
        return self.n / self.s if self.s > 0 else float("nan")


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
    update_step_rad: float = 0.05
    success_px: float = 3.0  # RMS true feature error at the end
    substeps: int = 5
    # frames averaged (per keypoint, ignoring misses) whenever the robot rests: the reference
    # image, the start and each exploratory motion. Pixel noise that changes from frame to
    # frame shrinks by sqrt(rest_frames); a detector's error on a static frame does not.
    rest_frames: int = 1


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


def vs_run(model: kin.ProjectionModel, q0: np.ndarray, q_ref: np.ndarray, cfg: VSConfig,
           perception: Perception, renderer=None, camera: Camera | None = None) -> VSRun:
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
        reads = perception.frames(rgb, uv_true, n) if hasattr(perception, "frames") else \
            [perception(rgb, uv_true) for _ in range(n)]
        frames = np.array([np.where(vis[:, None], uv, np.nan) for uv, vis in reads])
        found = np.isfinite(frames)
        n = found.sum(axis=0)
        return np.where(n > 0, np.where(found, frames, 0.0).sum(axis=0) / np.maximum(n, 1),
                        np.nan)

    s_star = at_rest(q_ref).ravel()  # the reference image's keypoints
    s0 = at_rest(q0).ravel()
    moved = []
    for j in range(len(q0)):  # small exploratory motions, one joint at a time
        dq = np.zeros_like(q0)
        dq[j] = cfg.explore_rad
        moved.append(at_rest(q0 + dq).ravel())
    est = ctl.make_estimator(cfg.estimator, ctl.exploratory_jacobian(s0, moved, cfg.explore_rad),
                             cfg.forgetting, min_step_rad=0.0)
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
        stopped = stopped or not np.all(np.isfinite(est.J[known])) or \
            not np.all(np.isfinite(q))
        e = s - s_star
        ok = np.isfinite(e) & known
        cmd = ctl.ibvs_velocity(est.J[ok], e[ok], cfg.gain, cfg.dq_max) \
            if ok.sum() >= len(q) and not stopped else np.zeros_like(q)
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
    e_ee = (s_true[:, -1] - s_ref[-1])
    run = VSRun(t, np.array(Q), s_true, np.array(M), s_ref, _progress(e, e[0]),
                _progress(e_ee, e_ee[0]), np.linalg.norm(e, axis=1), loop_s=timer.s,
                frames=timer.n)
    m = ctl.step_metrics(t, run.y, yfinal=1.0)  # progress signals: 0 at the start, 1 at the goal
    m_ee = ctl.step_metrics(t, run.y_ee, yfinal=1.0)
    tail = t >= t[-1] - 1.0
    rms_end = float(np.sqrt(np.mean((s_true[tail] - s_ref) ** 2)))
    run.metrics = {**m, **{f"ee_{k}": v for k, v in m_ee.items()}, "final_rms_px": rms_end,
                   # success is the accuracy reached (true features, last second); settling in
                   # the 2 % band is reported apart: for a small step that band lies below the
                   # jitter pixel noise induces through the loop (notebook 07)
                   "success": bool(rms_end <= cfg.success_px),
                   "settled_2pct": bool(np.isfinite(m["settling_s"])),
                   "safety_stop": stopped,
                   "initial_err_px": float(run.err_norm_px[0])}
    return run


def vs_targets(checker, spec, n: int, offset_rad: float, rng: np.random.Generator,
               max_tries: int = 10000) -> list[tuple[np.ndarray, np.ndarray]]:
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
        row = {"gain": float(g), "rise_s": np.mean([m["rise_s"] for m in ms]),
               "overshoot_pct_max": max(m["overshoot_pct"] for m in ms),
               "success_rate": np.mean([m["success"] for m in ms])}
        rows.append(row)
        if row["overshoot_pct_max"] <= max_overshoot_pct and row["success_rate"] == 1.0 and \
                (best is None or row["rise_s"] < best["rise_s"]):
            best = row
    if best is None:
        raise RuntimeError(f"no gain in {list(gains)} keeps overshoot <= {max_overshoot_pct}%")
    return best["gain"], rows


# ----------------------------------------------------------------------------- excavator PID


@dataclass
class PIDConfig:
    """Excavator loop settings (seed 002 ch. 5 where it says; the plant is our assumption)."""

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
    motor_rate_per_pwm: float = 0.004  # rad/s per PWM above the deadband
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
    la_tol_rad: float = 0.005
    la_deadband_pwm: float = 45.0
    # stop hysteresis of the latency-aware variant: a joint that reached la_tol_rad is held
    # until the mean of its error over la_resume_window_s exceeds la_resume_rad, the window
    # taken from estimates made after the stop (the latency and the filter's delay later):
    # a single noisy estimate does not restart it, nor do the estimates still in flight
    la_resume_rad: float = 0.05
    # ... and a joint is corrected only by a mean error beyond la_resume_z standard deviations
    # of its estimate (the solve's covariance under the perception's error model; 0: off):
    # a correction smaller than the estimate's own error chases the detector, not the joint
    la_resume_z: float = 0.0
    la_resume_window_s: float = 2.0
    la_filter_cutoff_hz: float = 0.0  # its own measurement filter; 0: the thesis's
    # a correction runs open loop on the motor model, by a mean judged on one window; it is
    # abandoned (the joint held, and judged again) once the Smith-predictor estimate, on frames
    # taken after it began, puts the joint past the reference by more than the correction's
    # gate: the window may have been biased by a link moving beside it (notebook 07, section 2)
    la_abandon_past: bool = False
    # outcome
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
    fc = cfg.la_filter_cutoff_hz if variant == "smith" and cfg.la_filter_cutoff_hz > 0 \
        else cfg.filter_cutoff_hz
    return signal.butter(cfg.filter_order, fc, fs=cfg.fs_hz)


def _filter_delay_ticks(b, a) -> int:
    """Controller ticks until a filter's step response first reaches 90 %."""
    step = signal.lfilter(b, a, np.ones(2000))
    return int(np.argmax(step >= 0.9))


def _time_to_steady(t: np.ndarray, x: np.ndarray, band: float) -> float:
    """First time after which every column of x (T, n) stays within ``band`` of its final
    value."""
    out = np.abs(x - x[-1]) > band
    bad = np.nonzero(out.any(axis=1))[0]
    return float(t[bad[-1] + 1]) if len(bad) and bad[-1] + 1 < len(t) else (
        float(t[0]) if not len(bad) else float("nan"))


def pid_run(model_true: kin.ProjectionModel, model_cal: kin.ProjectionModel, q0: np.ndarray,
            q_ref: np.ndarray, cfg: PIDConfig, variant: str, perception: Perception,
            renderer=None, camera: Camera | None = None,
            error_model: pose.LinkErrorModel | None = None) -> PIDRun:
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
    lat_steps = int(round(cfg.latency_s * cfg.plant_hz))
    motor = ctl.MotorModel(cfg.motor_rate_per_pwm, cfg.motor_deadband_pwm, 255.0)
    back = ctl.Backlash(cfg.backlash_rad, q0)
    if cfg.gain_unit not in ("deg", "rad"):
        raise ValueError(f"unknown PID gain unit {cfg.gain_unit!r}; choose 'deg' or 'rad'")
    per_rad = np.degrees(1.0) if cfg.gain_unit == "deg" else 1.0  # error units per rad
    kp_rad = np.multiply(cfg.kp, per_rad)
    pid = ctl.JointPID(kp_rad, np.multiply(cfg.ki, per_rad), np.multiply(cfg.kd, per_rad),
                       cfg.pwm_limit)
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
        believed = ctl.MotorModel(cfg.motor_rate_per_pwm * (1 + cfg.model_rate_rel_err),
                                  cfg.la_deadband_pwm, 255.0)
        smith = ctl.SmithPredictor(believed, q0, int(round(cfg.latency_s * cfg.fs_hz)), b, a)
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
                sol = pose.track_joint_angles(uv, vis, model_cal, prev_est,
                                              limit_margin_rad=cfg.limit_margin_rad,
                                              sqrt_info=W)
            except pose.PoseError:
                sol = None
            if sol is not None:  # otherwise keep the last estimate
                prev_est = sol.theta
                if W is not None:
                    prev_sd = np.sqrt(np.diag(sol.cov))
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
                    go = seen & (np.abs(e_mean) > np.maximum(cfg.la_resume_rad,
                                                             cfg.la_resume_z * sd_win))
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
                pwm = np.where(held, 0.0, np.clip(
                    np.sign(u) * (cfg.la_deadband_pwm + np.abs(u)), -cfg.pwm_limit,
                    cfg.pwm_limit))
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
    run = PIDRun(t, theta, np.array(Tm), np.array(Mm), np.array(Pw), q_ref, loop_s=timer.s,
                 frames=timer.n)
    ee = kin.keypoints(model_true.chain, theta[-1])[-1]
    ee_ref = kin.keypoints(model_true.chain, q_ref)[-1]
    tail = t >= t[-1] - cfg.hold_s
    swing = np.degrees(np.ptp(theta[tail], axis=0)).max()
    ee_err_cm = 100 * float(np.linalg.norm(ee - ee_ref))
    run.metrics = {
        "ee_err_cm": ee_err_cm,
        "joint_err_deg_mean": float(np.degrees(np.abs(theta[-1] - q_ref)).mean()),
        "joint_err_deg_max": float(np.degrees(np.abs(theta[-1] - q_ref)).max()),
        "tail_swing_deg": float(swing),
        "time_to_steady_s": _time_to_steady(t, theta, np.radians(cfg.stationary_deg)),
        "blind_stop_s": blind_ticks * dt_c,
        "success": bool(ee_err_cm <= cfg.success_ee_cm and swing <= cfg.stationary_deg),
    }
    return run


# ----------------------------------------------------------------------------- docking


def quad_corners(seg: np.ndarray, body: int) -> np.ndarray | None:
    """Four corners (4, 2) px of a quadrilateral's segmentation mask, upper-left first and
    clockwise in the image (the order of :meth:`kpwork.docking.Target.logo_corners`).

    A stand-in for a corner-keypoint detector: the mask's outer contour is reduced to four
    vertices (``approxPolyDP``), each side is refit by least squares to the contour points near
    it (``fitLine``) and neighbouring sides are intersected, which gives sub-pixel corners.
    None when the mask is missing, touches the image border (a clipped logo's outline has
    false corners) or does not reduce to four vertices.
    """
    mask = (seg == body).astype(np.uint8)
    if mask.sum() < 20 or mask[0].any() or mask[-1].any() or mask[:, 0].any() or \
            mask[:, -1].any():
        return None
    cs, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(cs, key=cv2.contourArea).reshape(-1, 2).astype(float)
    peri = cv2.arcLength(c.astype(np.float32), True)
    quad = cv2.approxPolyDP(c.astype(np.float32), 0.02 * peri, True).reshape(-1, 2)
    if len(quad) != 4:
        return None
    lines = []
    for i in range(4):
        p, r = quad[i], quad[(i + 1) % 4]
        d = r - p
        L = np.linalg.norm(d)
        # contour points within the side's middle 80 % and 2 px of it
        w = c - p
        s = w @ d / L**2
        dist = np.abs(w[:, 0] * d[1] - w[:, 1] * d[0]) / L
        pts = c[(s > 0.1) & (s < 0.9) & (dist < 2.0)]
        if len(pts) < 2:
            return None
        vx, vy, x0, y0 = cv2.fitLine(pts.astype(np.float32), cv2.DIST_L2, 0, 0.01, 0.01).ravel()
        lines.append((np.array([x0, y0]), np.array([vx, vy])))
    out = []
    for i in range(4):  # corner i joins side i-1 and side i
        (p1, d1), (p2, d2) = lines[i - 1], lines[i]
        A = np.array([d1, -d2]).T
        if abs(np.linalg.det(A)) < 1e-9:
            return None
        s = np.linalg.solve(A, p2 - p1)
        out.append(p1 + s[0] * d1)
    out = np.array(out)
    # contour pixels are pixel centres on the mask's inside edge: move half a pixel outwards
    ctr = out.mean(axis=0)
    out = out + 0.5 * np.sign(out - ctr)
    # order: upper-left first (least u + v), then clockwise in the image (y down)
    ang = np.arctan2(out[:, 1] - ctr[1], out[:, 0] - ctr[0])
    out = out[np.argsort(ang)]
    start = np.argmin(out.sum(axis=1))
    return np.roll(out, -start, axis=0)


@dataclass
class DockConfig:
    k_rho: float = 0.5
    k_alpha: float = 1.5
    k_beta: float = -0.4
    v_max_m_s: float = 0.25
    omega_max_rad_s: float = 0.6
    rho_align_m: float = 0.03
    control_hz: float = 10.0
    vision_hz: float = 5.0
    horizon_s: float = 40.0
    goal_range_m: float = 0.5
    stop_m: float = 0.002
    stop_rad: float = 0.005
    noise_px: float = 0.5  # added to the image points of both pipelines
    max_reproj_px: float = 3.0  # a pose that explains its points worse is discarded
    # a recommended pose whose lateral standard deviation (its covariance, first order) is
    # larger is discarded: the docking tolerance is about a centimetre
    max_lateral_sd_m: float = math.inf
    odom_noise_rel: float = 0.05  # wheel slip: the base moves (1 + N(0, this)) x the command
    success_cm: float = 1.0
    success_deg: float = 1.0


@dataclass
class DockRun:
    t_s: np.ndarray
    truth: np.ndarray  # (T, 3) lateral, range, yaw
    estimate: np.ndarray  # (T, 3)
    vision_ok: np.ndarray  # (T,) a vision estimate arrived at this step
    metrics: dict = field(default_factory=dict)
    loop_s: float = 0.0
    frames: int = 0


def _world_pose(d: np.ndarray) -> np.ndarray:
    """(x, y, heading) in the world of a docking pose (lateral, range, yaw)."""
    return np.array([d[0], -d[1], d[2] + np.pi / 2])


def _docking(p: np.ndarray) -> np.ndarray:
    return np.array([p[0], -p[1], float(ctl._wrap(p[2] - np.pi / 2))])


def lateral_sd_m(result: pnp.PnPResult, target: dk.Target, T_base_cam: np.ndarray) -> float:
    """First-order standard deviation (m) of the docking pose's lateral coordinate implied by
    a PnP result's covariance (``result.cov_xi``, from the residuals at the solution)."""
    return float(result.std_of(lambda T: dk.docking_from_estimate(T, target, T_base_cam)[:1])[0])


def estimate_docking(pipeline: str, frame, scene: dk.DockScene, camera: Camera,
                     target: dk.Target, T_base_cam: np.ndarray, noise_px: float,
                     rng: np.random.Generator, max_reproj_px: float = 3.0,
                     max_lateral_sd_m: float = math.inf, stats: dict | None = None
                     ) -> np.ndarray | None:
    """Docking pose (3,) from one rendered frame, or None when the pipeline cannot see.

    ``"recommended"``: the twelve logo corners from the masks (:func:`quad_corners`) plus
    ``noise_px``, :func:`kpwork.pnp.solve_pnp_recommended`, the pose read as ``-R^T t``;
    a pose whose lateral standard deviation (:func:`lateral_sd_m`) exceeds
    ``max_lateral_sd_m`` is refused (counted in ``stats["refused_sd"]``, and every
    standard deviation appended to ``stats["lateral_sd_m"]``, when ``stats`` is given).
    ``"paper"``: seed 004's pipeline: the six box corners of the masks plus noise,
    ``solvePnP`` ITERATIVE, ``tvec`` read as the robot's position in the board frame.
    Either returns None when a logo is clipped by the image border, the solver fails, or the
    pose reprojects its points worse than ``max_reproj_px`` (RMS).
    """
    if pipeline == "recommended":
        cs = [quad_corners(frame.seg, b) for b in scene.logo_ids]
        if any(c is None for c in cs):
            return None
        uv = np.concatenate(cs) + rng.normal(0.0, noise_px, (12, 2))
        try:
            r = pnp.solve_pnp_recommended(target.object_points("corners"), uv, camera)
        except pnp.PnPError:
            return None
        if r.reproj_rms_px > max_reproj_px:
            return None
        sd = lateral_sd_m(r, target, T_base_cam)
        if stats is not None:
            stats.setdefault("lateral_sd_m", []).append(sd)
        if not sd <= max_lateral_sd_m:
            if stats is not None:
                stats["refused_sd"] = stats.get("refused_sd", 0) + 1
            return None
        return dk.docking_from_estimate(r.T_cam_obj, target, T_base_cam)
    if pipeline == "paper":
        boxes = dk.boxes_from_segmentation(frame.seg, scene.logo_ids)
        W, H = camera.width, camera.height
        if np.isnan(boxes).any() or (boxes[..., 0] < 0).any() or (boxes[..., 1] < 0).any() \
                or (boxes[..., 0] > W - 1).any() or (boxes[..., 1] > H - 1).any():
            return None
        uv = boxes.reshape(-1, 2) + rng.normal(0.0, noise_px, (6, 2))
        try:
            r = pnp.solve_pnp(target.object_points("box"), uv, camera, "iterative")
        except pnp.PnPError:
            return None
        if r.reproj_rms_px > max_reproj_px:
            return None
        d = dk.docking_from_estimate(r.T_cam_obj, target, T_base_cam)
        tv = dk.read_position(r.T_cam_obj, "tvec")  # seed 004's reading of the position
        return np.array([tv[0] - target.board_w_m / 2, tv[2], d[2]])
    raise ValueError(f"unknown docking pipeline {pipeline!r}; choose 'recommended' or 'paper'")


def dock_segmentation(scene: dk.DockScene, camera: Camera, T_world_cam: np.ndarray
                      ) -> np.ndarray:
    """``scene.render(camera, T_world_cam).seg`` alone, the same array (a test compares).

    Both docking pipelines read a frame's segmentation and nothing else; the colour image and
    the depth of a full render (their buffers, background fill and remaps) cost more than the
    rasterisation itself at the C920's 960x720. The same pinhole canvas and nearest-sample
    remap table as :meth:`kpwork.render.Scene.render` (``near`` 0.02, ``far`` 6 m as
    :meth:`kpwork.docking.DockScene.render`).
    """
    from .render import Light, _camera_key, _distortion_maps

    near, far = 0.02, 6.0
    cam = camera.copy(T_cam_world=geo.inverse(T_world_cam))
    maps = None
    if cam.has_distortion:
        pin, _, maps = _distortion_maps(_camera_key(cam), 1)
        cam = pin.copy(T_cam_world=cam.T_cam_world)
    light = Light()
    W, H = cam.width, cam.height
    seg = pb.getCameraImage(
        W, H, cam.pybullet_view_matrix(), cam.pybullet_projection_matrix(near, far),
        lightDirection=list(light.direction), lightColor=list(light.color),
        lightAmbientCoeff=light.ambient, lightDiffuseCoeff=light.diffuse,
        lightSpecularCoeff=light.specular, shadow=int(light.shadow),
        renderer=pb.ER_TINY_RENDERER, physicsClientId=scene.scene.client)[4]
    seg = np.asarray(seg, dtype=np.int32).reshape(H, W)
    seg[seg < 0] = -1
    if maps is None:
        return seg
    return cv2.remap(seg.astype(np.float32), *maps, interpolation=cv2.INTER_NEAREST,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=-1).astype(np.int32)


def dock_run(start: np.ndarray, pipeline: str, cfg: DockConfig, scene: dk.DockScene,
             camera: Camera, target: dk.Target, T_base_cam: np.ndarray,
             rng: np.random.Generator) -> DockRun:
    """Dock from ``start`` (lateral, range, yaw) to (0, ``goal_range_m``, 0).

    The controller runs at ``control_hz`` on the pose estimate: each vision frame replaces it,
    in between it is propagated by odometry (the commands sent; the simulated base follows
    them with a relative slip of ``odom_noise_rel``, so odometry alone drifts). The run ends
    when the estimate is within ``stop_m`` / ``stop_rad`` of the goal, or at the horizon.
    """
    ctrl = ctl.PolarController(cfg.k_rho, cfg.k_alpha, cfg.k_beta, cfg.v_max_m_s,
                               cfg.omega_max_rad_s, cfg.rho_align_m)
    goal = np.array([0.0, cfg.goal_range_m, 0.0])
    g = _world_pose(goal)
    R_Gw = np.array([[np.cos(g[2]), np.sin(g[2])], [-np.sin(g[2]), np.cos(g[2])]])
    dt = 1.0 / cfg.control_hz
    every = max(1, int(round(cfg.control_hz / cfg.vision_hz)))
    timer = _Timer()
    p = _world_pose(np.asarray(start, float))
    p_est = None
    T, E, V = [], [], []
    stats: dict = {}
    n_steps = int(round(cfg.horizon_s * cfg.control_hz))
    for k in range(n_steps):
        got = False
        if k % every == 0:
            t0 = time.perf_counter()
            T_wb = dk.T_world_base(*_docking(p))
            fr = Frame(rgb=None, depth=None, seg=dock_segmentation(scene, camera,
                                                                   T_wb @ T_base_cam))
            d = estimate_docking(pipeline, fr, scene, camera, target, T_base_cam, cfg.noise_px,
                                 rng, cfg.max_reproj_px, cfg.max_lateral_sd_m, stats)
            timer.s += time.perf_counter() - t0
            timer.n += 1
            if d is not None:
                p_est, got = _world_pose(d), True
        if p_est is None:  # nothing seen yet: stay
            v = w = 0.0
        else:
            xy = R_Gw @ (p_est[:2] - g[:2])
            pose_G = np.array([xy[0], xy[1], float(ctl._wrap(p_est[2] - g[2]))])
            v, w = ctrl(pose_G)
            if np.hypot(*xy) < cfg.stop_m and abs(pose_G[2]) < cfg.stop_rad:
                v = w = 0.0
        T.append(_docking(p))
        E.append(_docking(p_est) if p_est is not None else np.full(3, np.nan))
        V.append(got)
        if v == 0.0 and w == 0.0 and p_est is not None:
            break
        slip = 1.0 + cfg.odom_noise_rel * rng.normal(size=2)
        p = ctl.unicycle_step(p, v * slip[0], w * slip[1], dt)
        if p_est is not None:
            p_est = ctl.unicycle_step(p_est, v, w, dt)
    truth = np.array(T)
    run = DockRun(np.arange(len(T)) * dt, truth, np.array(E), np.array(V), loop_s=timer.s,
                  frames=timer.n)
    err = truth[-1] - goal
    pos_cm = 100 * float(np.hypot(err[0], err[1]))
    yaw_deg = float(np.degrees(abs(ctl._wrap(err[2]))))
    run.metrics = {"pos_err_cm": pos_cm, "yaw_err_deg": yaw_deg, "time_s": float(run.t_s[-1]),
                   "vision_rate": float(np.mean(V)),
                   "refused_sd": int(stats.get("refused_sd", 0)),
                   "lateral_sd_cm_median": 100 * float(np.median(stats["lateral_sd_m"]))
                   if stats.get("lateral_sd_m") else float("nan"),
                   "success": bool(pos_cm <= cfg.success_cm and yaw_deg <= cfg.success_deg)}
    return run


def dock_starts(n: int, range_m: tuple[float, float], lateral_frac: float,
                yaw_jitter_deg: float, rng: np.random.Generator) -> list[np.ndarray]:
    """``n`` start poses (lateral, range, yaw) facing the board centre plus jitter."""
    return [dk.docking_pose(T) for T in dk.random_base_poses(n, range_m, lateral_frac,
                                                             yaw_jitter_deg, rng)]


def T_cam_base(camera: Camera, spec) -> np.ndarray:
    """Robot base -> camera for a camera whose ``T_cam_world`` is set."""
    return camera.T_cam_world @ spec.T_world_base

