"""Controllers of the three closed loops (notebook 07), free of rendering and simulation.

* Uncalibrated image-based visual servoing (seed 000): the image Jacobian ``J = ds/dq``
  (features (2K,) per joint (n,), px/rad) is estimated online, never taken from the robot
  model. Two estimators: :class:`BroydenJacobian` (the rank-one secant update of Jagersand and
  Hosoda-Asada) and :class:`RLSJacobian` (exponentially weighted recursive least squares, the
  alternative; seed 000's lab code used a windowed estimate, which RLS with forgetting
  approximates). Both start from :func:`exploratory_jacobian`, small motions of one joint at a
  time. The law is ``dq/dt = -gain J^+ (s - s*)`` (:func:`ibvs_velocity`).
* The excavator's joint loop (seed 002 ch. 5): actuator effects (:func:`deadband`,
  :func:`saturate`, :class:`Backlash`), Algorithm 2 (:func:`algorithm2`) on top of
  ``simple_pid`` (whose integral is clamped to the output limits: anti-windup), and a
  :class:`SmithPredictor` as the latency-aware variant.
* The differential-drive docking controller in polar coordinates (Siegwart & Nourbakhsh,
  *Introduction to Autonomous Mobile Robots*, §3.6): :class:`PolarController`.
* :func:`step_metrics`: rise, settling and overshoot from python-control's ``step_info``.

Units are SI inside (rad, m, s); PWM is the motor driver's unitless duty value (±255 full).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import control as ct
import numpy as np
from scipy import signal

# ----------------------------------------------------------------------------- visual servoing


def broyden_update(J: np.ndarray, dq: np.ndarray, ds: np.ndarray, alpha: float = 1.0) -> np.ndarray:
    """Broyden's rank-one update of an image Jacobian.

    Parameters
    ----------
    J : (m, n) current estimate of ``ds/dq`` (px/rad).
    dq : (n,) joint displacement since the last update (rad).
    ds : (m,) feature displacement measured over the same interval (px).
    alpha : step in (0, 1]; with 1 the result satisfies the secant condition
        ``J_new @ dq == ds`` exactly.

    Returns
    -------
    (m, n) updated estimate: ``J + alpha (ds - J dq) dq^T / (dq^T dq)``.

    Raises ValueError for a zero ``dq`` (the secant direction is undefined).
    """
    J, dq, ds = np.asarray(J, float), np.asarray(dq, float), np.asarray(ds, float)
    nn = float(dq @ dq)
    if nn == 0.0:
        raise ValueError("broyden_update: dq is zero; the secant direction is undefined")
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"broyden_update: alpha must be in (0, 1], got {alpha}")
    return J + alpha * np.outer(ds - J @ dq, dq) / nn


def _usable_rows(J: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """(m,) rows an update may change: the feature was measured at both ends (``ds`` finite)
    and its row is known (a feature missed during exploration has a NaN row, and no secant
    can start one)."""
    return np.isfinite(ds) & np.isfinite(J).all(axis=1)


class BroydenJacobian:
    """Online image Jacobian by Broyden updates; steps shorter than ``min_step_rad`` are
    skipped (their feature change is mostly pixel noise).

    The update is row by row (each row's correction depends on its own feature alone), so a
    feature missed in one frame leaves only its own two rows as they were."""

    name = "broyden"

    def __init__(self, J0: np.ndarray, alpha: float = 1.0, min_step_rad: float = 1e-3) -> None:
        self.J = np.array(J0, dtype=float)
        self.alpha, self.min_step = alpha, min_step_rad

    def update(self, dq: np.ndarray, ds: np.ndarray) -> bool:
        """Fold in one (dq (n,), ds (m,)) pair, NaN where a feature was not measured;
        returns whether any row was updated."""
        ds = np.asarray(ds, float)
        rows = _usable_rows(self.J, ds)
        if np.linalg.norm(dq) <= self.min_step or not rows.any():
            return False
        self.J[rows] = broyden_update(self.J[rows], dq, ds[rows], self.alpha)
        return True


class RLSJacobian:
    """Image Jacobian by exponentially weighted recursive least squares.

    Minimises ``sum_k lambda^(N-k) |ds_k - J dq_k|^2`` over the rows of J (they share one
    inverse-information matrix ``P`` (n, n), since every row sees the same regressor ``dq``).
    ``forgetting`` = lambda in (0, 1]; ``p0`` the initial ``P = p0 I`` (rad^-2); ``p_max``
    caps the trace of P, so that P cannot blow up while the robot rests (no excitation).
    """

    name = "rls"

    def __init__(
        self,
        J0: np.ndarray,
        forgetting: float = 0.95,
        p0: float = 100.0,
        p_max: float = 1e4,
        min_step_rad: float = 1e-3,
    ) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"RLSJacobian: forgetting must be in (0, 1], got {forgetting}")
        self.J = np.array(J0, dtype=float)
        n = self.J.shape[1]
        self.P = p0 * np.eye(n)
        self.lam, self.p_max, self.min_step = forgetting, p_max, min_step_rad

    def update(self, dq: np.ndarray, ds: np.ndarray) -> bool:
        """As :meth:`BroydenJacobian.update`: rows whose feature is NaN keep their values.
        They share ``P``, which every update shrinks, so a row that misses updates ends a
        little more confident than its own data would make it."""
        dq, ds = np.asarray(dq, float), np.asarray(ds, float)
        rows = _usable_rows(self.J, ds)
        if np.linalg.norm(dq) <= self.min_step or not rows.any():
            return False
        Pdq = self.P @ dq
        k = Pdq / (self.lam + dq @ Pdq)  # (n,) gain
        self.J[rows] = self.J[rows] + np.outer(ds[rows] - self.J[rows] @ dq, k)
        self.P = (self.P - np.outer(k, Pdq)) / self.lam
        self.P = 0.5 * (self.P + self.P.T)
        tr = np.trace(self.P)
        if tr > self.p_max:
            self.P *= self.p_max / tr
        return True


def make_estimator(kind: str, J0: np.ndarray, forgetting: float = 0.95, min_step_rad: float = 1e-3):
    """``"broyden"`` or ``"rls"`` estimator started at ``J0``."""
    if kind == "broyden":
        return BroydenJacobian(J0, min_step_rad=min_step_rad)
    if kind == "rls":
        return RLSJacobian(J0, forgetting=forgetting, min_step_rad=min_step_rad)
    raise ValueError(f"unknown Jacobian estimator {kind!r}; choose 'broyden' or 'rls'")


def exploratory_jacobian(s0: np.ndarray, moved: list[np.ndarray], delta_rad: float) -> np.ndarray:
    """Initial Jacobian (m, n) from one small motion per joint: column j is
    ``(s_j - s0) / delta_rad`` where ``s_j`` (m,) was measured with joint j moved by
    ``delta_rad`` and the others at rest. No robot model enters."""
    if delta_rad == 0:
        raise ValueError("exploratory_jacobian: delta_rad must be non-zero")
    return np.stack([(np.asarray(s, float) - s0) / delta_rad for s in moved], axis=1)


def ibvs_velocity(J: np.ndarray, e: np.ndarray, gain: float, dq_max: float) -> np.ndarray:
    """Joint velocity (n,) rad/s of ``-gain J^+ e`` (e = s - s*, (m,) px), scaled down as a
    whole (direction kept) when a joint would exceed ``dq_max`` rad/s."""
    dq = -gain * np.linalg.pinv(J, rcond=1e-6) @ e
    peak = np.abs(dq).max()
    return dq * (dq_max / peak) if peak > dq_max else dq


# ----------------------------------------------------------------------------- actuators


def saturate(x, limit: float):
    """Clip to ``[-limit, limit]``."""
    if limit <= 0:
        raise ValueError(f"saturate: limit must be positive, got {limit}")
    return np.clip(x, -limit, limit)


def deadband(x, width: float):
    """Motor deadband: zero for ``|x| < width``, else ``x - sign(x) width`` (the part of the
    command above the friction threshold drives the motor)."""
    x = np.asarray(x, float)
    if width < 0:
        raise ValueError(f"deadband: width must be >= 0, got {width}")
    return np.where(np.abs(x) < width, 0.0, x - np.sign(x) * width)


class Backlash:
    """Play of ``gap`` (total, same unit as the input) between a motor and its joint: the
    output follows only once the input has crossed the gap (the classical hysteresis model)."""

    def __init__(self, gap: float, x0) -> None:
        if gap < 0:
            raise ValueError(f"Backlash: gap must be >= 0, got {gap}")
        self.half = gap / 2
        self.y = np.array(x0, dtype=float)

    def __call__(self, x) -> np.ndarray:
        x = np.asarray(x, float)
        self.y = np.clip(self.y, x - self.half, x + self.half)
        return self.y.copy()


def algorithm2(
    pwm,
    err_rad,
    tol_rad: float = 0.05,
    lo: float = 30.0,
    bump: float = 50.0,
    literal_tolerance: bool = False,
) -> np.ndarray:
    """Seed 002 Algorithm 2 applied to PID outputs ``pwm`` (n,) with errors ``err_rad`` (n,).

    ``|pwm| < bump`` becomes ``±bump`` when ``|pwm| >= lo``, else 0; then a joint within
    ``tol_rad`` of its reference gets 0. Line 22 of the thesis reads ``theta_ref - theta_m <=
    tol`` without an absolute value, which would also stop every joint with a negative error;
    ``literal_tolerance=True`` applies it as printed, the default applies ``|err| <= tol``.
    """
    p = np.array(pwm, dtype=float)
    e = np.asarray(err_rad, float)
    small = np.abs(p) < bump
    p = np.where(small & (np.abs(p) >= lo), np.sign(p) * bump, np.where(small, 0.0, p))
    stop = e <= tol_rad if literal_tolerance else np.abs(e) <= tol_rad
    return np.where(stop, 0.0, p)


class JointPID:
    """One ``simple_pid.PID`` per joint, output clamped to ``±limit`` (simple-pid clamps its
    integral to the same limits: anti-windup); derivative on the measurement."""

    def __init__(self, kp, ki, kd, limit: float) -> None:
        from simple_pid import PID

        kp, ki, kd = (
            np.broadcast_to(np.asarray(g, float), np.shape(kp) or (1,)) for g in (kp, ki, kd)
        )
        self.pids = [
            PID(
                float(p),
                float(i),
                float(d),
                setpoint=0.0,
                sample_time=None,
                output_limits=(-limit, limit),
            )
            for p, i, d in zip(kp, ki, kd, strict=True)
        ]

    def __call__(self, ref: np.ndarray, meas: np.ndarray, dt: float) -> np.ndarray:
        out = np.empty(len(self.pids))
        for j, pid in enumerate(self.pids):
            pid.setpoint = float(ref[j])
            out[j] = pid(float(meas[j]), dt=dt)
        return out


@dataclass
class MotorModel:
    """Joint rate (rad/s) from a PWM command: saturation, deadband, then linear.

    ``rate = rate_per_pwm * deadband(saturate(pwm, pwm_limit), deadband_pwm)``.
    """

    rate_per_pwm: float
    deadband_pwm: float
    pwm_limit: float

    def rate(self, pwm) -> np.ndarray:
        return self.rate_per_pwm * deadband(saturate(pwm, self.pwm_limit), self.deadband_pwm)


class SmithPredictor:
    """Latency-aware feedback: the delayed, filtered measurement corrected by a plant model.

    The controller's estimate of the current angles is ``y_meas + m(t) - F(m(t - L))``: the
    model's angles ``m`` (integrated from the commands sent) minus the same model delayed by
    the latency ``L`` and passed through the same filter F as the measurement. With an exact
    model the correction cancels the delay and the filter, so the loop acts on the present.

    Parameters
    ----------
    model : :class:`MotorModel` the controller believes in.
    theta0 : (n,) initial angles (rad); ``delay_steps``: latency in controller periods;
    b, a : the measurement filter's coefficients (``a = [1]``, ``b = [1]`` for none).
    """

    def __init__(self, model: MotorModel, theta0, delay_steps: int, b, a) -> None:
        self.model = model
        self.m = np.array(theta0, dtype=float)
        self.buf = deque([self.m.copy()] * (delay_steps + 1), maxlen=delay_steps + 1)
        self.b, self.a = np.atleast_1d(np.asarray(b, float)), np.atleast_1d(np.asarray(a, float))
        self.zi = None
        if max(len(self.a), len(self.b)) > 1:
            self.zi = signal.lfilter_zi(self.b, self.a)[:, None] * self.m[None, :]  # (order, n)

    def predict(self, y_meas: np.ndarray) -> np.ndarray:
        """Current-angle estimate (n,) from the newest filtered measurement (n,)."""
        delayed = self.buf[0]
        if self.zi is None:  # no filter: gain b/a
            fm = delayed * (self.b[0] / self.a[0])
        else:
            f, self.zi = signal.lfilter(self.b, self.a, delayed[None, :], axis=0, zi=self.zi)
            fm = f[0]
        return np.asarray(y_meas, float) + self.m - fm

    def advance(self, pwm: np.ndarray, dt: float) -> None:
        """Integrate the model over one controller period with the command sent."""
        self.m = self.m + self.model.rate(pwm) * dt
        self.buf.append(self.m.copy())


# ----------------------------------------------------------------------------- docking


class PolarController:
    """Differential-drive docking controller in polar coordinates (Siegwart & Nourbakhsh).

    With the goal frame G (x forward along the goal heading) and the robot at ``(x, y,
    theta)`` in G: ``rho = |(x, y)|``, ``alpha = -theta + atan2(-y, -x)``, ``beta = -theta -
    alpha``; ``v = k_rho rho``, ``omega = k_alpha alpha + k_beta beta``. Locally exponentially
    stable when ``k_rho > 0``, ``k_beta < 0`` and ``k_alpha - k_rho > 0`` (checked here).
    A goal behind the robot (``|alpha| > pi/2``) is approached in reverse.
    ``v_max`` / ``omega_max`` scale both commands by one factor, keeping the path's curvature.
    Within ``rho_align`` of the goal, where alpha is the angle of a vector shorter than the
    pose estimate's noise, the law switches to final alignment (our addition, not the
    textbook's): ``v = k_rho x_fwd`` (the goal's distance along the heading) and
    ``omega = -k_alpha theta``. ``rho_align = 0`` keeps the textbook law everywhere.
    """

    def __init__(
        self,
        k_rho: float,
        k_alpha: float,
        k_beta: float,
        v_max: float = 0.3,
        omega_max: float = 1.0,
        rho_align: float = 0.0,
    ) -> None:
        bad = []
        if not k_rho > 0:
            bad.append(f"k_rho > 0 (got {k_rho})")
        if not k_beta < 0:
            bad.append(f"k_beta < 0 (got {k_beta})")
        if not k_alpha - k_rho > 0:
            bad.append(f"k_alpha - k_rho > 0 (got {k_alpha} - {k_rho} = {k_alpha - k_rho})")
        if bad:
            raise ValueError(
                "polar docking gains violate the stability condition: " + "; ".join(bad)
            )
        self.k_rho, self.k_alpha, self.k_beta = k_rho, k_alpha, k_beta
        self.v_max, self.omega_max, self.rho_align = v_max, omega_max, rho_align

    @staticmethod
    def polar(pose_G: np.ndarray) -> tuple[float, float, float, float]:
        """(rho, alpha, beta, direction) of a pose (x, y, theta) in the goal frame."""
        x, y, th = pose_G
        rho = float(np.hypot(x, y))
        alpha = _wrap(np.arctan2(-y, -x) - th)
        direction = 1.0
        if abs(alpha) > np.pi / 2:  # goal behind: drive backwards (heading flipped by pi)
            direction = -1.0
            alpha = _wrap(np.arctan2(y, x) - th)
        beta = _wrap(-th - alpha)
        return rho, alpha, beta, direction

    def __call__(self, pose_G: np.ndarray) -> tuple[float, float]:
        """Commands (v m/s, omega rad/s) for the robot at ``pose_G`` (x, y, theta)."""
        rho, alpha, beta, d = self.polar(pose_G)
        if rho < self.rho_align:
            x, y, th = pose_G
            v = -self.k_rho * (x * np.cos(th) + y * np.sin(th))
            w = -self.k_alpha * float(_wrap(th))
        else:
            v = d * self.k_rho * rho
            w = self.k_alpha * alpha + self.k_beta * beta
        s = max(1.0, abs(v) / self.v_max, abs(w) / self.omega_max)
        return v / s, w / s


def unicycle_step(pose: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    """Exact unicycle motion (x, y, theta) over ``dt`` at constant ``v``, ``omega``."""
    x, y, th = pose
    if abs(omega) < 1e-9:
        return np.array([x + v * dt * np.cos(th), y + v * dt * np.sin(th), th])
    r = v / omega
    th1 = th + omega * dt
    return np.array(
        [x + r * (np.sin(th1) - np.sin(th)), y - r * (np.cos(th1) - np.cos(th)), _wrap(th1)]
    )


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# ----------------------------------------------------------------------------- metrics


def step_metrics(t_s: np.ndarray, y: np.ndarray, yfinal: float | str) -> dict[str, float]:
    """Step-response figures of a sampled response ``y`` (T,) at times ``t_s`` (T,) s.

    python-control's ``step_info``: 10-90 % rise time, settling time in the 2 % and 5 %
    bands of ``yfinal``, overshoot in percent of ``yfinal``, peak time. Keys: ``rise_s``,
    ``settling_s`` (2 %), ``settling_5pct_s``, ``overshoot_pct``, ``peak_s``.

    ``yfinal`` is the value the response steps to: a number (the reference; 1.0 for a
    progress signal, 0 at the start and 1 at the goal), or ``"final"`` for the response's own
    last sample (a response that has settled within the record). Every figure is relative to
    it, so a wrong one gives wrong figures (a system of DC gain 2.5 read against 1.0: 169 %
    overshoot instead of 7.5 %), so it has no default.

    A response that never reaches 90 % of ``yfinal``, or is not finite, gives NaN for all of
    them (step_info has no answer there); settling times are NaN when the response is outside
    the band at the last sample (it has not settled within the record).
    """
    t, y = np.asarray(t_s, float), np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1 or len(t) < 3:
        raise ValueError(
            f"step_metrics needs two (T,) arrays with T >= 3, got {t.shape}, {y.shape}"
        )
    if isinstance(yfinal, str):
        if yfinal != "final":
            raise ValueError(f"yfinal must be a number or 'final', got {yfinal!r}")
        yfinal = float(y[-1])
    yfinal = float(yfinal)
    keys = ("rise_s", "settling_s", "settling_5pct_s", "overshoot_pct", "peak_s")
    if (
        not np.isfinite(yfinal)
        or not np.all(np.isfinite(y))
        or yfinal == y[0]
        or not ((y - y[0]) * np.sign(yfinal - y[0]) >= 0.9 * abs(yfinal - y[0])).any()
    ):
        return dict.fromkeys(keys, float("nan"))
    i2 = ct.step_info(y, t, final_output=yfinal, SettlingTimeThreshold=0.02)
    i5 = ct.step_info(y, t, final_output=yfinal, SettlingTimeThreshold=0.05)

    def settled(info, band):  # step_info reports the record's end for a response still out
        return (
            float(info["SettlingTime"])
            if abs(y[-1] - yfinal) <= band * abs(yfinal - y[0])
            else float("nan")
        )

    return {
        "rise_s": float(i2["RiseTime"]),
        "settling_s": settled(i2, 0.02),
        "settling_5pct_s": settled(i5, 0.05),
        "overshoot_pct": float(i2["Overshoot"]),
        "peak_s": float(i2["PeakTime"]),
    }
