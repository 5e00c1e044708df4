"""Notebook 07's studies: setup from params, the three experiments, their tables and plots
(the seed's figures and the metrics: :mod:`.tables`).

The loops are in :mod:`kpwork.control_sim`, the controllers in :mod:`kpwork.control`; this
module only wires params to them and summarises (degrees and centimetres at this edge).
"""

from __future__ import annotations

import os
import pickle
import sys
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from ... import control_sim as cs
from ... import datasets, params, robots
from ... import docking as dk
from ... import kinematics as kin
from ... import parallel as par
from ...camera import Camera
from ...fileio import resolve
from ...params import ParamsError
from ...render import PairRenderer


@dataclass
class Setup:
    cam_true: Camera  # renders and scores (stage 01's ground truth)
    cam_cal: Camera  # what the excavator's joint_angles is given (stage 01's calibration)
    specs: dict
    models_true: dict  # robot -> ProjectionModel through the true camera
    model_cal_excavator: kin.ProjectionModel
    vs_cfg: cs.VSConfig
    pid_cfg: cs.PIDConfig
    dock_cfg: cs.DockConfig
    dock_camera: Camera
    dock_target: dk.Target
    T_base_cam_dock: np.ndarray


#: the motor's full drive (seed 002 §5.5: "the maximum operation PWM limit of [-255, 255]")
PWM_FULL = 255.0
#: where ``motor_rate_per_pwm`` comes from (param ``motor_rate_source``)
MOTOR_RATE_SOURCES = ("urdf_velocity", "assumed")


def motor_rate_from_velocity(spec, deadband_pwm: float, pwm_full: float = PWM_FULL) -> float:
    """The motor rate (rad/s per PWM above the deadband) at which full drive turns each joint
    at its URDF velocity limit (seed 002 Appendix A: 0.4 rad/s for every joint). Raises when
    the active joints' limits differ (one rate serves every motor)."""
    import pybullet as pb

    client = pb.connect(pb.DIRECT)
    try:
        robot = robots.PybulletRobot(spec, client)
        v = [
            pb.getJointInfo(robot.body, robot.joint_index[j], physicsClientId=client)[11]
            for j in spec.active_joints
        ]
    finally:
        pb.disconnect(client)
    if np.ptp(v) > 1e-12:
        raise ValueError(
            f"robot {spec.name!r}: the active joints' velocity limits {v} differ; "
            "one motor rate cannot match them all"
        )
    return float(v[0] / (pwm_full - deadband_pwm))


def ee_offset_m(spec, tip_link: str = "bucket_tip_link") -> np.ndarray:
    """(3,) the end-effector point (the origin of ``tip_link``: the bucket's tip) in the frame
    of the spec's last keypoint (the bucket's marker), constant since both sit on one link."""
    import pybullet as pb

    client = pb.connect(pb.DIRECT)
    try:
        robot = robots.PybulletRobot(spec, client)
        robot.set_q(spec.sample_range.mean(axis=1))
        if tip_link not in robot.link_index:
            raise ValueError(f"robot {spec.name!r} has no link {tip_link!r}")
        T_w_kp = robot.T_world_markers()[-1]
        p = robot.T_world_link(tip_link)[:3, 3]
    finally:
        pb.disconnect(client)
    return T_w_kp[:3, :3].T @ (p - T_w_kp[:3, 3])


def check_motor_rate(P, spec) -> float:
    """The motor rate notebook 07 freezes: with ``motor_rate_source: urdf_velocity`` the
    param must be the rate derived from the URDF (to 0.1 %), so the number in the params is
    the evidence's and no other; returns the derived rate (nan for ``assumed``)."""
    if P.motor_rate_source not in MOTOR_RATE_SOURCES:
        raise ParamsError(
            f"motor_rate_source {P.motor_rate_source!r}: choose one of {MOTOR_RATE_SOURCES}"
        )
    if P.motor_rate_source == "assumed":
        return float("nan")
    r = motor_rate_from_velocity(spec, P.motor_deadband_pwm)
    if abs(P.motor_rate_per_pwm - r) > 1e-3 * r:
        raise ParamsError(
            f"motor_rate_per_pwm {P.motor_rate_per_pwm:g} is not the rate "
            f"motor_rate_source 'urdf_velocity' gives ({r:.6g} rad/s per PWM: "
            f"the URDF velocity limit over {PWM_FULL:g} - motor_deadband_pwm "
            f"{P.motor_deadband_pwm:g}); set it to {r:.6g} or name the source "
            "'assumed'"
        )
    return r


def setup(P) -> Setup:
    """Cameras, robots, models and loop settings from notebook 07's params."""
    kp, ki, kd = P.pid_kp, P.pid_ki, P.pid_kd
    if not len(kp) == len(ki) == len(kd) == 4:
        raise ParamsError(
            f"pid_kp, pid_ki, pid_kd need 4 values each (one per excavator "
            f"joint), got {P.pid_kp!r}, {P.pid_ki!r}, {P.pid_kd!r}"
        )
    cal_dir = resolve(P.calibration_dir)
    cam_true = Camera.load(cal_dir / "camera_true.json")
    cam_cal = Camera.load(cal_dir / "camera.json")
    specs = {r: robots.load_spec(r) for r in ("panda", "excavator")}
    check_motor_rate(P, specs["excavator"])
    chains = {r: kin.chain_from_spec(s) for r, s in specs.items()}
    models = {
        r: kin.ProjectionModel(cam_true, cs.T_cam_base(cam_true, s), chains[r])
        for r, s in specs.items()
    }
    m_cal = kin.ProjectionModel(
        cam_cal, cs.T_cam_base(cam_cal, specs["excavator"]), chains["excavator"]
    )
    vs = params.build(cs.VSConfig, P, gain=P.vs_gain_ladder[0])
    pid = params.build(
        cs.PIDConfig,
        P,
        kp=tuple(kp),
        ki=tuple(ki),
        kd=tuple(kd),
        ee_offset_m=tuple(ee_offset_m(specs["excavator"]).tolist()),
    )
    dock = params.build(cs.DockConfig, P, max_lateral_sd_m=P.dock_max_lateral_sd_cm / 100)
    cam_dock = dk.c920(
        P.c920_fx_px,
        P.c920_fy_px,
        P.c920_cx_px,
        P.c920_cy_px,
        (P.c920_k1, P.c920_k2, 0.0, 0.0, 0.0),
    )
    return Setup(
        cam_true,
        cam_cal,
        specs,
        models,
        m_cal,
        vs,
        pid,
        dock,
        cam_dock,
        dk.Target(),
        dk.T_base_cam(P.c920_height_m),
    )


# ----------------------------------------------------------------------------- workers
#
# The moves of a study are independent: each runs as one task of kpwork.parallel (in this
# process for workers = 1, else a pool of spawned processes), with a random stream of its own
# spawned from the study's seed and the move's key (control_sim.spawn_rng), so a
# move's result does not depend on the moves before it nor on the process that ran it.


class _Sim:
    """A worker's state: the setup, and a renderer per robot and the docking scene, each
    built on first use. A spawned worker runs the detector on one thread (two workers share
    the machine's cores; notebook 04's detectors gave the same numbers on 1 and 2 threads)."""

    def __init__(self, S: Setup) -> None:
        import multiprocessing as mp

        self.S = S
        self._renderers: dict[str, PairRenderer] = {}
        self._dock: dk.DockScene | None = None
        if mp.parent_process() is not None:  # a pool's process, not the notebook's
            import cv2

            cv2.setNumThreads(1)
            if "torch" in sys.modules:
                sys.modules["torch"].set_num_threads(1)
            else:  # torch reads it when a detector first imports it (not imported otherwise)
                os.environ["OMP_NUM_THREADS"] = "1"

    def renderer(self, robot: str) -> PairRenderer:
        if robot not in self._renderers:
            self._renderers[robot] = PairRenderer(self.S.specs[robot])
        return self._renderers[robot]

    def dock_scene(self) -> dk.DockScene:
        if self._dock is None:
            self._dock = dk.DockScene(self.S.dock_target, husky=False)
        return self._dock

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        if self._dock is not None:
            self._dock.scene.close()
        self._renderers, self._dock = {}, None


def _close(sim: _Sim) -> None:
    sim.close()


def _run_tasks(S: Setup, fn, items: list, workers: int, desc: str) -> list:
    """``fn(sim, item)`` for every item through :mod:`kpwork.parallel`, in order.

    In this process the setup and the items are copied through pickle first, as a worker
    receives them: an unpickled array is a fresh contiguous copy, where the original may be a
    view, and numpy's sums over them can differ in the last bit (measured: 1e-15 relative in
    ``final_rms_px``); so one process and several give the same numbers."""
    if workers <= 1:
        S, items = pickle.loads(pickle.dumps((S, items)))
    it = par.imap_ordered(fn, items, workers=workers, init=_Sim, initargs=(S,), teardown=_close)
    return list(tqdm(it, total=len(items), desc=desc, leave=False))


# ----------------------------------------------------------------------------- visual servoing


#: what a detector of each robot is for in notebook 07, named when a checkpoint of another
#: robot is given (``Perception.require_robot``)
_FOR = {
    "panda": "notebook 07's visual servoing reads detector_panda_path",
    "excavator": "notebook 07's excavator PID reads detector_excavator_path",
}


@dataclass
class VSJob:
    """One servoing study: every (q0, q_ref) pair under one perception and config.
    ``stream`` keys its moves' random streams (``perception.for_move((stream, i))``): studies
    with the same perception need different streams to draw different noise."""

    label: str
    pairs: list
    perception: cs.Perception
    cfg: cs.VSConfig
    render: bool
    stream: int = 0


def _vs_task(sim: _Sim, item) -> cs.VSRun:
    q0, qr, perception, cfg, render = item
    ctx = sim.renderer("panda") if render else None
    return cs.vs_run(sim.S.models_true["panda"], q0, qr, cfg, perception, ctx, sim.S.cam_true)


def vs_studies(
    S: Setup, jobs: list[VSJob], workers: int = 1
) -> list[tuple[pd.DataFrame, list[cs.VSRun], float]]:
    """:func:`vs_study` of several studies at once (their moves share one pool, so the
    workers stay busy until the last move of all)."""
    items, spans = [], []
    for job in jobs:
        job.perception.require_robot("panda", _FOR["panda"])
        render = job.render or job.perception.needs_image  # a detector needs frames
        spans.append((len(items), len(job.pairs), render))
        items += [
            (q0, qr, job.perception.for_move((job.stream, i)), job.cfg, render)
            for i, (q0, qr) in enumerate(job.pairs)
        ]
    runs_all = _run_tasks(S, _vs_task, items, workers, "servo " + ", ".join(j.label for j in jobs))
    out = []
    for job, (start, n, render) in zip(jobs, spans, strict=True):
        runs = runs_all[start : start + n]
        rows = [{"case": job.label, "target": i, **r.metrics} for i, r in enumerate(runs)]
        loop_s = sum(r.loop_s for r in runs)
        hz = sum(r.frames for r in runs) / loop_s if render and loop_s > 0 else float("nan")
        out.append((pd.DataFrame(rows), runs, hz))
    return out


def vs_study(
    S: Setup,
    pairs,
    perception: cs.Perception,
    cfg: cs.VSConfig,
    render: bool,
    label: str,
    stream: int = 0,
    workers: int = 1,
) -> tuple[pd.DataFrame, list[cs.VSRun], float]:
    """Run every (q0, q_ref) pair; one row per run, the runs, and frames per second of the
    loop (render + perceive + estimate + control), NaN when nothing was timed. ``stream``:
    see :class:`VSJob`; ``workers``: processes (the results do not depend on it)."""
    return vs_studies(S, [VSJob(label, pairs, perception, cfg, render, stream)], workers)[0]


def vs_summary(df: pd.DataFrame) -> pd.DataFrame:
    cols = [
        "rise_s",
        "settling_s",
        "settling_5pct_s",
        "overshoot_pct",
        "ee_rise_s",
        "ee_settling_s",
        "final_rms_px",
    ]
    g = df.groupby("case", sort=False)
    out = g[cols].agg(["mean", "std"])
    out.columns = [f"{a}_{b}" for a, b in out.columns]
    out["success_rate"] = g["success"].mean()
    return out


def plot_vs(run: cs.VSRun, title: str):
    """Seed 000 Figs. 7-8: the keypoint trajectories in the image; error norm and each
    feature's error against time."""
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    for k in range(run.s_true.shape[1]):
        ax[0].plot(run.s_true[:, k, 0], run.s_true[:, k, 1], "-", lw=1.2)
        ax[0].plot(*run.s_true[0, k], "ko", ms=4)
        ax[0].plot(*run.s_ref[k], "r+", ms=10)
    ax[0].invert_yaxis()
    ax[0].set(xlabel="u (px)", ylabel="v (px)", title=f"{title}: keypoints (o start, + goal)")
    ax[1].plot(run.t_s, run.err_norm_px)
    ax[1].set(xlabel="t (s)", ylabel="|s - s*| (px)", title="feature error norm")
    e = (run.s_true - run.s_ref).reshape(len(run.t_s), -1)
    ax[2].plot(run.t_s, e, lw=0.8)
    ax[2].set(xlabel="t (s)", ylabel="feature error (px)", title="individual feature errors")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- docking


def _dock_task(sim: _Sim, item) -> cs.DockRun:
    start, pipeline, rng = item
    S = sim.S
    return cs.dock_run(
        start,
        pipeline,
        S.dock_cfg,
        sim.dock_scene(),
        S.dock_camera,
        S.dock_target,
        S.T_base_cam_dock,
        rng,
    )


def dock_study(
    S: Setup, starts, pipelines: list[str], rng: np.random.Generator, workers: int = 1
) -> tuple[pd.DataFrame, dict, float]:
    """Every start under every pipeline; rows, runs keyed (pipeline, i), vision frames per
    second. Run (p, i) draws its noise and wheel slip from a generator spawned from ``rng``'s
    seed sequence with the key (p, i) (``rng`` itself is not drawn from); ``workers``:
    processes (the results do not depend on it)."""
    keys = [(pl, i) for pl in pipelines for i in range(len(starts))]
    items = [(starts[i], pl, cs.spawn_rng(rng, (pipelines.index(pl), i))) for pl, i in keys]
    out = _run_tasks(S, _dock_task, items, workers, "dock " + ", ".join(pipelines))
    runs = dict(zip(keys, out, strict=True))
    rows = [
        {
            "pipeline": pl,
            "start": i,
            "lateral_m": starts[i][0],
            "range_m": starts[i][1],
            "yaw_deg": np.degrees(starts[i][2]),
            **runs[(pl, i)].metrics,
        }
        for pl, i in keys
    ]
    loop_s = sum(r.loop_s for r in out)
    frames = sum(r.frames for r in out)
    return pd.DataFrame(rows), runs, frames / loop_s if loop_s > 0 else float("nan")


def dock_summary(df: pd.DataFrame) -> pd.DataFrame:
    g = df.groupby("pipeline", sort=False)
    out = g[
        ["pos_err_cm", "yaw_err_deg", "time_s", "vision_rate", "refused_sd", "lateral_sd_cm_median"]
    ].mean()
    out["pos_err_cm_median"] = g["pos_err_cm"].median()
    out["success_rate"] = g["success"].mean()
    return out


def plot_dock(runs: dict, goal_range_m: float, clip_m: float = 2.5):
    """Docking paths seen from above, one panel per pipeline (x lateral, y range)."""
    pls = sorted({p for p, _ in runs})
    fig, axes = plt.subplots(1, len(pls), figsize=(6 * len(pls), 5), squeeze=False)
    for ax, pl in zip(axes[0], pls, strict=True):
        for (p, _), r in runs.items():
            if p != pl:
                continue
            tr = np.clip(r.truth[:, :2], -clip_m, clip_m)
            ax.plot(tr[:, 0], tr[:, 1], "-", lw=1)
            ax.plot(*tr[0], "ko", ms=3)
        ax.plot([-0.1, 0.1], [0, 0], "k-", lw=4, label="board")
        ax.plot(0, goal_range_m, "r+", ms=12, label="goal")
        ax.set(
            xlabel="lateral (m)",
            ylabel="range (m)",
            title=f"docking paths: {pl}",
            xlim=(-clip_m / 2, clip_m / 2),
            ylim=(-0.1, clip_m),
        )
        ax.set_aspect("equal")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def valid_pairs(
    S: Setup, robot: str, n: int, offset_rad: float, margin_px: float, rng: np.random.Generator
):
    """``n`` (start, reference) configurations of ``robot`` in the true camera's view."""
    chk = datasets.ConfigChecker(S.specs[robot], S.cam_true, margin_px)
    try:
        return cs.vs_targets(chk, S.specs[robot], n, offset_rad, rng)
    finally:
        chk.close()
