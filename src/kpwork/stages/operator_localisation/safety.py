"""Notebook 08's safety monitor (its z_d chosen on validation, the approaches and the
pipeline's frame rate), the 2D keypoints the rig's triangulation gives back to each camera,
and the notebook's figures."""

from __future__ import annotations

import concurrent.futures as cf
import time
from types import SimpleNamespace

import numpy as np
import pandas as pd

from ... import humanoid as hu
from ... import operator_cell as oc
from ... import posenet as pn
from ... import safety as sf
from ... import triangulation as tri
from .rig import (  # noqa: F401
    detect,
    people_3d,
    records,
    triangulate,
    triangulate_all,
)


# ------------------------------------------------------------------ 2D from 3D
def reprojected_2d(cams, rec, pred, people, max_reproj_px, min_score) -> np.ndarray:
    """(N, 17, 4) ``pred`` with each keypoint moved to the projection of its robust
    all-camera triangulation (the other cameras' evidence brought back into each view, what
    a multi-camera monitor can report as 2D); a keypoint without a 3D point keeps the
    detector's. Confidence and expected OKS (the ranking score) stay the detector's."""
    X = triangulate_all(cams, people, range(len(cams)), "robust", max_reproj_px, min_score)
    row = {(p.frame, p.pid): i for i, p in enumerate(people)}
    out = pred.copy()
    for j, r in enumerate(rec.itertuples()):
        x = X[row[(r.frame, r.pid)]]
        ok = np.isfinite(x).all(1)
        if ok.any():
            out[j, ok, :2] = cams[r.cam].project(x[ok])
    return out


# ------------------------------------------------------------------ safety
def monitor_radii(P) -> dict:
    return {
        "limb": P.monitor_limb_radius_m,
        "torso": P.monitor_torso_radius_m,
        "head": P.monitor_head_radius_m,
    }


def estimate_people(det, cams, views, max_reproj_px, min_score, n_people=None, peaks=1):
    """(F, people) lists of robust 3D keypoints from the rig's views of each frame, each
    heat map's ``peaks`` strongest local maxima to choose from."""
    rec = records(views)
    if n_people is not None:
        rec = rec[rec.pid < n_people].reset_index(drop=True)
    pred, pk = detect(det, rec, peaks)
    ppl = people_3d(rec, pred, len(cams), pk)
    Xs = triangulate_all(cams, ppl, range(len(cams)), "robust", max_reproj_px, min_score)
    X = {(p.frame, p.pid): x for p, x in zip(ppl, Xs, strict=True)}
    return X, {(p.frame, p.pid): p.P for p in ppl}


def z_d_validation(
    P, S, cell, det, cams, val, max_reproj_px, min_score
) -> tuple[dict, pd.DataFrame]:
    """The monitor's sensing uncertainty Z_d: the ``z_d_quantile`` quantile of how much its
    distance exceeds the true body-to-robot distance, over validation people nearer than
    ``z_d_near_m``; for the detector-fed monitor and the one fed by true keypoints."""
    X, T = estimate_people(det, cams, val.views, max_reproj_px, min_score, peaks=P.heatmap_peaks)
    mon = sf.CapsuleMonitor(cell.client, cell.robot.body, monitor_radii(P))
    rows = []
    for (f, pid), x in X.items():
        cell.set_state(val.states[f])
        d_true = sf.body_distance(cell.client, cell.people[pid].body, cell.robot.body)
        rows.append(
            dict(
                frame=f,
                pid=pid,
                d_true=d_true,
                d_est=mon.distance(x),
                d_truth_kp=mon.distance(T[(f, pid)]),
            )
        )
    df = pd.DataFrame(rows)
    near = df[df.d_true < P.z_d_near_m]
    q = P.z_d_quantile
    out = {
        "z_d_m": max(0.0, float((near.d_est - near.d_true).quantile(q))) if len(near) else 0.0,
        "z_d_truth_kp_m": max(0.0, float((near.d_truth_kp - near.d_true).quantile(q)))
        if len(near)
        else 0.0,
        "z_d_people": float(len(near)),
    }
    return out, df


def plan_approaches(P, S, cell, rng) -> list[SimpleNamespace]:
    """Scripted walks towards the robot (the ``walk`` clip, facing it, the arm moving): half
    whose true body-to-robot distance falls below S_p (ISO terms without Z_d), half that stay
    beyond; an approach whose closest distance falls within ``approach_band_m`` of S_p is
    redrawn (neither verdict is meaningful there)."""
    s_p = S.iso["S_p"]
    clip = cell.clip("walk")
    out, want = [], {True: P.n_approaches // 2, False: P.n_approaches - P.n_approaches // 2}
    for _ in range(50 * P.n_approaches):
        if not any(want.values()):
            break
        bearing = rng.uniform(-np.radians(70), np.radians(70))
        r_stop = rng.uniform(0.35, min(s_p + 1.0, P.approach_start_m - 0.3))
        phase, t0, c0 = rng.uniform(0, 1, 7), rng.uniform(0, 6), rng.uniform(0, clip.duration_s)
        states, d = [], []
        n_move = int(
            np.ceil(max(P.approach_start_m - r_stop, 0) / P.approach_speed_mps * P.approach_fps)
        )
        for k in range(n_move + P.approach_hold_frames):
            t = k / P.approach_fps
            r = max(r_stop, P.approach_start_m - P.approach_speed_mps * t)
            tc = c0 + min(t, n_move / P.approach_fps)
            st = {
                "q": oc.panda_q(t0 + t, phase),
                "people": [("walk", tc, r * np.cos(bearing), r * np.sin(bearing), bearing + np.pi)],
            }
            cell.set_state(st)
            states.append(st)
            d.append(sf.body_distance(cell.client, cell.people[0].body, cell.robot.body))
        d = np.array(d)
        haz = bool(d.min() < s_p)
        if abs(d.min() - s_p) < P.approach_band_m or want[haz] == 0:
            continue
        want[haz] -= 1
        out.append(SimpleNamespace(states=states, d_true=d, hazardous=haz))
    if any(want.values()):
        raise RuntimeError(
            f"could not draw {P.n_approaches} approaches outside the band; missing {want}"
        )
    return out


def start_renders(P, S, approaches=()) -> cf.Future:
    """Render the validation and test frames (the rig; validation and test clips, drawn
    from their own random stream: the same frames whatever the training renders) and the
    frames of ``approaches`` in a background thread, on ``max(1, workers - train_threads)``
    processes: they need no net, so they render while it trains. The future's result is
    ``(val, test, approach_views)``."""
    rng = np.random.default_rng(P.seed + 5)
    sets = {
        split: oc.random_states(rng, n, S.split[split], S.area, P.p_second)
        for split, n in (("val", P.n_val_frames), ("test", P.n_test_frames))
    }
    app_states = [st for a in approaches for st in a.states]
    w = max(1, P.workers - P.train_threads)

    def work():
        out = [
            SimpleNamespace(
                states=st,
                views=oc.render_states(st, S.rig, "test", S.cfg, workers=w, keep_rgb=k == "test"),
            )
            for k, st in sets.items()
        ]
        views = oc.render_states(app_states, S.rig, "test", S.cfg, workers=w)
        return out[0], out[1], views

    pool = cf.ThreadPoolExecutor(1, thread_name_prefix="kpwork-08-renders")
    fut = pool.submit(work)
    pool.shutdown(wait=False)
    return fut


def run_approaches(P, S, cell, det, cams, approaches, views, max_reproj_px, min_score) -> None:
    """Add to each approach ``d_est`` (the detector-fed monitor on its frames' rig ``views``,
    :func:`start_renders`) and ``d_truth_kp`` (the same monitor fed by the true
    keypoints)."""
    X, T = estimate_people(
        det, cams, views, max_reproj_px, min_score, n_people=1, peaks=P.heatmap_peaks
    )
    mon = sf.CapsuleMonitor(cell.client, cell.robot.body, monitor_radii(P))
    f = 0
    for a in approaches:
        a.d_est, a.d_truth_kp = [], []
        for st in a.states:
            cell.set_state(st)
            a.d_est.append(mon.distance(X[(f, 0)]) if (f, 0) in X else np.nan)
            a.d_truth_kp.append(mon.distance(T[(f, 0)]) if (f, 0) in T else np.nan)
            f += 1
        a.d_est, a.d_truth_kp = np.array(a.d_est), np.array(a.d_truth_kp)


def pipeline_fps(det, cams, cell, P, views, states, max_reproj_px, min_score) -> dict:
    """Frames per second of the monitor after the render (every camera's crops through the
    net in one batch, robust triangulation, capsule distances of every person) over
    ``timing_frames`` test frames: ``fps`` at the median frame time (other jobs on the cores
    stall single frames), ``fps_mean`` at the mean."""
    mon = sf.CapsuleMonitor(cell.client, cell.robot.body, monitor_radii(P))
    n = min(P.timing_frames, len(views))
    times = []
    for f in range(n):
        cell.set_state(states[f])
        t0 = time.perf_counter()
        people, crops, As = [], [], []
        for c, v in enumerate(views[f]):
            for p in v.people:
                crop, A = det.crop(v.rgb, p.box)
                crops.append(crop)
                As.append(A)
                people.append((c, p.pid))
        _, pk = det.predict_crops(np.stack(crops), P.heatmap_peaks)
        for pid in sorted({q for _, q in people}):
            uv = np.full((len(cams), hu.K, P.heatmap_peaks, 2), np.nan)
            sc = np.zeros((len(cams), hu.K, P.heatmap_peaks))
            for j, (c, q) in enumerate(people):
                if q == pid:
                    Ai = pn.invert_affine(As[j])
                    uv[c] = pn.apply_affine(Ai, pk[j, ..., :2].reshape(-1, 2)).reshape(uv[c].shape)
                    sc[c] = pk[j, ..., 2]
            # the strongest peak is the decoded keypoint (top1's observation)
            person = SimpleNamespace(uv=uv[:, :, 0], score=sc[:, :, 0], peak_uv=uv, peak_score=sc)
            X = triangulate(cams, person, range(len(cams)), "robust", max_reproj_px, min_score)
            mon.distance(X)
        times.append(time.perf_counter() - t0)
    return {"fps": 1.0 / float(np.median(times)), "fps_mean": n / float(np.sum(times))}


def cpu_seconds() -> float:
    """CPU seconds (user + system) of this process and of its finished worker processes."""
    import resource

    return float(
        sum(
            r.ru_utime + r.ru_stime
            for r in (
                resource.getrusage(resource.RUSAGE_SELF),
                resource.getrusage(resource.RUSAGE_CHILDREN),
            )
        )
    )


# ------------------------------------------------------------------ figures
def _skeleton(ax, X, style, label=None):
    for i, (a, b) in enumerate(hu.SKELETON):
        if np.isfinite(X[[a, b]]).all():
            ax.plot(*X[[a, b]].T, style, lw=1.2, label=label if i == 0 else None)


def fig_cell(S, cams_est, P_people):
    """The cell from above and the side: cameras (true, calibrated), the robot base, people."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for c, e in zip(S.rig, cams_est, strict=True):
        t, te = c.T_world_cam[:3, 3], e.T_world_cam[:3, 3]
        ax.scatter(*t, c="k", marker="o")
        ax.scatter(*te, c="r", marker="x")
        z = c.T_world_cam[:3, 2] * 0.6
        ax.plot(*np.stack([t, t + z]).T, "k-", lw=0.8)
        ax.text(*t, c.name, fontsize=8)
    ax.scatter(0, 0, 0, c="b", s=60, marker="s", label="robot base")
    for X in P_people:
        _skeleton(ax, X, "g-")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=8)
    ax.set_title("cameras: true (o) and calibrated (x); people of one test frame", fontsize=9)
    return fig


def fig_detections(views, rec, pred, frame: int):
    from ... import report

    sel = (rec.frame == frame).to_numpy()
    imgs, pts, titles = [], [], []
    for c, v in enumerate(views[frame]):
        m = sel & (rec.cam == c).to_numpy()
        imgs.append(v.rgb)
        pts.append(pred[m][..., :2].reshape(-1, 2) if m.any() else None)
        titles.append(f"{v.camera}: {int(m.sum())} people")
    return report.image_grid(imgs, titles, pts, cols=len(imgs))


def fig_skeleton_3d(X, T):
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    _skeleton(ax, T, "k-", "truth")
    _skeleton(ax, X, "r--", "triangulated (robust, all cameras)")
    ax.legend(fontsize=8)
    ax.set_title(f"MPJPE {tri.mpjpe_mm(X, T):.1f} mm", fontsize=9)
    return fig


def fig_mpjpe(cams_tab: pd.DataFrame, noise_tab: pd.DataFrame):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for m, g in cams_tab.groupby("method"):
        g = g.groupby("cams").mpjpe_mm.mean()
        ax[0].plot(g.index, g.values, "o-", label=m)
    ax[0].set_xlabel("cameras")
    ax[0].set_ylabel("MPJPE (mm)")
    ax[0].legend()
    ax[1].plot(noise_tab.noise_px, noise_tab.mpjpe_mm, "o-")
    ax[1].set_xlabel("pixel noise on the true projections (px)")
    ax[1].set_ylabel("MPJPE (mm), all cameras, linear")
    fig.tight_layout()
    return fig


def fig_distances(approaches, s_p: float, z_d: float, n: int = 6):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, n, figsize=(2.6 * n, 2.6), sharey=True)
    picks = [a for a in approaches if a.hazardous][: n // 2] + [
        a for a in approaches if not a.hazardous
    ][: n - n // 2]
    for ax, a in zip(axes, picks, strict=False):
        ax.plot(a.d_true, "k-", label="true body")
        ax.plot(a.d_est, "r.-", label="monitor (detector)")
        ax.plot(a.d_truth_kp, "b:", label="monitor (true keypoints)")
        ax.axhline(s_p, color="k", lw=0.6)
        ax.axhline(s_p + z_d, color="r", lw=0.6, ls="--")
        al = sf.alarms(a.d_est, s_p + z_d)
        ax.plot(np.flatnonzero(al), np.full(al.sum(), 0.05), "rv", ms=4)
        ax.set_title("hazardous" if a.hazardous else "safe", fontsize=8)
        ax.set_xlabel("frame")
    axes[0].set_ylabel("distance to the robot (m)")
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    return fig
