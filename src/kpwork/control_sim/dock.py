"""A differential-drive base docking on seed 004's board with the polar controller, its pose
from the recommended PnP estimator on the twelve logo corners of each rendered frame, or from
the paper's box-corner pipeline; odometry bridges vision frames."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np
import pybullet as pb

from .. import control as ctl
from .. import docking as dk
from .. import geometry as geo
from .. import pnp
from ..camera import Camera
from ..render import Frame
from .perception import _Timer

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
    if mask.sum() < 20 or mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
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


def estimate_docking(
    pipeline: str,
    frame,
    scene: dk.DockScene,
    camera: Camera,
    target: dk.Target,
    T_base_cam: np.ndarray,
    noise_px: float,
    rng: np.random.Generator,
    max_reproj_px: float = 3.0,
    max_lateral_sd_m: float = math.inf,
    stats: dict | None = None,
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
        if (
            np.isnan(boxes).any()
            or (boxes[..., 0] < 0).any()
            or (boxes[..., 1] < 0).any()
            or (boxes[..., 0] > W - 1).any()
            or (boxes[..., 1] > H - 1).any()
        ):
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


def dock_segmentation(scene: dk.DockScene, camera: Camera, T_world_cam: np.ndarray) -> np.ndarray:
    """``scene.render(camera, T_world_cam).seg`` alone, the same array (a test compares).

    Both docking pipelines read a frame's segmentation and nothing else; the colour image and
    the depth of a full render (their buffers, background fill and remaps) cost more than the
    rasterisation itself at the C920's 960x720. The same pinhole canvas and nearest-sample
    remap table as :meth:`kpwork.render.Scene.render` (``near`` 0.02, ``far`` 6 m as
    :meth:`kpwork.docking.DockScene.render`).
    """
    from ..render import Light, nearest_remap

    near, far = 0.02, 6.0
    cam, maps = nearest_remap(camera.copy(T_cam_world=geo.inverse(T_world_cam)))
    light = Light()
    W, H = cam.width, cam.height
    seg = pb.getCameraImage(
        W,
        H,
        cam.pybullet_view_matrix(),
        cam.pybullet_projection_matrix(near, far),
        lightDirection=list(light.direction),
        lightColor=list(light.color),
        lightAmbientCoeff=light.ambient,
        lightDiffuseCoeff=light.diffuse,
        lightSpecularCoeff=light.specular,
        shadow=int(light.shadow),
        renderer=pb.ER_TINY_RENDERER,
        physicsClientId=scene.scene.client,
    )[4]
    seg = np.asarray(seg, dtype=np.int32).reshape(H, W)
    seg[seg < 0] = -1
    if maps is None:
        return seg
    return cv2.remap(
        seg.astype(np.float32),
        *maps,
        interpolation=cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=-1,
    ).astype(np.int32)


def dock_run(
    start: np.ndarray,
    pipeline: str,
    cfg: DockConfig,
    scene: dk.DockScene,
    camera: Camera,
    target: dk.Target,
    T_base_cam: np.ndarray,
    rng: np.random.Generator,
) -> DockRun:
    """Dock from ``start`` (lateral, range, yaw) to (0, ``goal_range_m``, 0).

    The controller runs at ``control_hz`` on the pose estimate: each vision frame replaces it,
    in between it is propagated by odometry (the commands sent; the simulated base follows
    them with a relative slip of ``odom_noise_rel``, so odometry alone drifts). The run ends
    when the estimate is within ``stop_m`` / ``stop_rad`` of the goal, or at the horizon.
    """
    ctrl = ctl.PolarController(
        cfg.k_rho, cfg.k_alpha, cfg.k_beta, cfg.v_max_m_s, cfg.omega_max_rad_s, cfg.rho_align_m
    )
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
            fr = Frame(
                rgb=None, depth=None, seg=dock_segmentation(scene, camera, T_wb @ T_base_cam)
            )
            d = estimate_docking(
                pipeline,
                fr,
                scene,
                camera,
                target,
                T_base_cam,
                cfg.noise_px,
                rng,
                cfg.max_reproj_px,
                cfg.max_lateral_sd_m,
                stats,
            )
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
    run = DockRun(
        np.arange(len(T)) * dt, truth, np.array(E), np.array(V), loop_s=timer.s, frames=timer.n
    )
    err = truth[-1] - goal
    pos_cm = 100 * float(np.hypot(err[0], err[1]))
    yaw_deg = float(np.degrees(abs(ctl._wrap(err[2]))))
    run.metrics = {
        "pos_err_cm": pos_cm,
        "yaw_err_deg": yaw_deg,
        "time_s": float(run.t_s[-1]),
        "vision_rate": float(np.mean(V)),
        "refused_sd": int(stats.get("refused_sd", 0)),
        "lateral_sd_cm_median": 100 * float(np.median(stats["lateral_sd_m"]))
        if stats.get("lateral_sd_m")
        else float("nan"),
        "success": bool(pos_cm <= cfg.success_cm and yaw_deg <= cfg.success_deg),
    }
    return run


def dock_starts(
    n: int,
    range_m: tuple[float, float],
    lateral_frac: float,
    yaw_jitter_deg: float,
    rng: np.random.Generator,
) -> list[np.ndarray]:
    """``n`` start poses (lateral, range, yaw) facing the board centre plus jitter."""
    return [
        dk.docking_pose(T)
        for T in dk.random_base_poses(n, range_m, lateral_frac, yaw_jitter_deg, rng)
    ]
