"""Notebook 08's glue: the cell and its cameras from params, their board calibration, the
training and test renders, the 2D scores, the triangulation studies and the safety monitor.

Honesty notes. Person boxes come from each render's segmentation, and the person a box belongs
to is known in every camera: they stand in for a person detector and a cross-view association
(COCO's ground-truth-box protocol); everything after the box (keypoints, 3D, distances) is
estimated. The cameras used for 3D are the calibrated ones, never the true ones.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pandas as pd

from ... import calibration as cal
from ... import humanoid as hu
from ... import metrics as km
from ... import operator_cell as oc
from ... import params
from ... import posenet as pn
from ... import posenet_hr as hr
from ... import safety as sf
from ... import triangulation as tri


# ------------------------------------------------------------------ setup
def setup(P) -> SimpleNamespace:
    """The true rig, the clip splits, the person area and the net's settings from params."""
    rng = np.random.default_rng(P.seed)
    split = {k: list(getattr(P, f"{k}_clips")) for k in ("train", "val", "test")}
    seen = [c for v in split.values() for c in v]
    if len(set(seen)) != len(seen):
        raise ValueError(f"train_clips, val_clips and test_clips must not share a clip: {split}")
    for c in seen:
        hu.MotionClip.load(c)  # names a missing clip
    az = list(P.cam_azimuths_deg)[: P.n_cams]
    if len(az) < P.n_cams:
        raise ValueError(f"cam_azimuths_deg lists {len(az)} azimuths for n_cams = {P.n_cams}")
    rig = [
        camera_at(P, np.radians(a), P.cam_radius_m, P.cam_height_m, rng, f"cam{i}")
        for i, a in enumerate(az)
    ]
    cfg = params.build(hr.NetConfig, P)
    tc = params.build(pn.TrainConfig, P)
    area = (P.person_x_min_m, P.person_x_max_m, P.person_y_min_m, P.person_y_max_m)
    iso = sf.iso_separation_distance(
        P.iso_v_h_mps,
        P.iso_v_r_mps,
        P.iso_t_r_s,
        P.iso_t_s_s,
        P.iso_stop_m,
        P.iso_intrusion_m,
        0.0,
        P.iso_z_r_m,
    )
    return SimpleNamespace(
        rng=rng,
        split=split,
        az_deg=az,
        rig=rig,
        cfg=cfg,
        tc=tc,
        area=area,
        centre=np.array([P.cell_cx_m, 0.0, P.target_z_m]),
        iso=iso,
    )


def camera_at(P, az_rad: float, radius_m: float, height_m: float, rng, name: str):
    """A camera on the ring facing the cell centre; its intrinsics spread by
    ``intrinsics_spread`` (relative) around the nominal lens, as real units differ."""
    s = P.intrinsics_spread
    fx = P.fx_px * (1 + s * rng.uniform(-1, 1))
    K = np.array(
        [
            [fx, 0, (P.image_width_px - 1) / 2 + s * 100 * rng.uniform(-1, 1)],
            [
                0,
                fx * (1 + 0.2 * s * rng.uniform(-1, 1)),
                (P.image_height_px - 1) / 2 + s * 100 * rng.uniform(-1, 1),
            ],
            [0, 0, 1],
        ]
    )
    dist = [P.k1 * (1 + 3 * s * rng.uniform(-1, 1)), P.k2, 0.0, 0.0, 0.0]
    centre = np.array([P.cell_cx_m, 0.0, P.target_z_m])
    target = centre + rng.normal(0, 0.05, 3)
    return oc.look_camera(
        oc.ring_eye(az_rad, radius_m, height_m, centre),
        target,
        K,
        dist,
        P.image_width_px,
        P.image_height_px,
        name,
    )


def train_cameras(P, S, n: int, rng, units: int = 8) -> list:
    """``n`` training cameras around the cell, none within ``train_azimuth_gap_deg`` of a rig
    camera's azimuth (the test views are held out), radius and height varied. Their lenses
    are ``units`` draws of the rig's spread, each reused at many poses (a render caches its
    distortion maps per lens: a new lens per view cost more than the render)."""
    lenses = [camera_at(P, 0.0, P.cam_radius_m, P.cam_height_m, rng, "unit") for _ in range(units)]
    out = []
    while len(out) < n:
        a = rng.uniform(0, 360)
        gap = min(abs((a - b + 180) % 360 - 180) for b in S.az_deg)
        if gap < P.train_azimuth_gap_deg:
            continue
        pose = camera_at(
            P,
            np.radians(a),
            P.cam_radius_m * rng.uniform(0.75, 1.2),
            P.cam_height_m * rng.uniform(0.6, 1.2),
            rng,
            f"train{len(out)}",
        )
        lens = lenses[len(out) % units]
        out.append(pose.copy(K=lens.K, dist=lens.dist))
    return out


# ------------------------------------------------------------------ calibration
def calibrate_rig(P, S) -> tuple[list, pd.DataFrame]:
    """Each rig camera's intrinsics from ``calib_views`` ChArUco views, then its
    camera-to-base pose from ``calib_base_views`` views of a large board at surveyed poses in
    the base frame (notebook 01's methods); the truth only scores the result."""
    rng = np.random.default_rng(P.seed + 1)
    small = cal.CharucoBoard(
        squares_x=7,
        squares_y=5,
        square_m=P.calib_square_m,
        marker_m=0.75 * P.calib_square_m,
        px_per_square=64,
    )
    big = cal.CharucoBoard(
        squares_x=7,
        squares_y=5,
        square_m=P.base_square_m,
        marker_m=0.75 * P.base_square_m,
        px_per_square=64,
    )
    est, rows = [], []
    for cam in S.rig:
        c0 = cam.copy(T_cam_world=np.eye(4))
        poses = cal.sample_board_poses(
            small, c0, P.calib_views, rng, distance_m=(P.calib_near_m, P.calib_far_m)
        )
        views = cal.render_board_views(small, [c0], poses, supersample=3, noise_std=2.0, rng=rng)
        mono = cal.calibrate_mono(
            small, cal.detect_views(small, views[0]), (cam.width, cam.height), name=cam.name
        )
        T_base_boards = {}
        for k in range(P.calib_base_views):  # upright, on the camera's axis, facing it
            d = rng.uniform(P.base_near_m, P.base_far_m)
            R = cam.T_world_cam[:3, :3] @ oc.geo.exp_so3(rng.uniform(-0.3, 0.3, 3))
            w, h = big.size_m
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = (
                cam.T_world_cam[:3, :3] @ np.r_[rng.uniform(-0.15, 0.15, 2) * d, d]
                + cam.T_world_cam[:3, 3]
                - R @ np.array([w / 2, h / 2, 0.0])
            )
            T_base_boards[f"{cam.name}_view{k:03d}"] = T
        bviews = cal.render_board_views(
            big,
            [cam],
            [cam.T_cam_world @ T for T in T_base_boards.values()],
            supersample=3,
            noise_std=2.0,
            rng=rng,
        )
        det = cal.detect_views(big, bviews[0])
        T_cam_base, rms = cal.camera_to_base(big, det, T_base_boards, mono.camera)
        e = mono.camera.copy(T_cam_world=T_cam_base)
        est.append(e)
        t_err, r_err = cal.pose_errors(T_cam_base, cam.T_cam_world)
        # T_cam_base's translation carries the rotation error times the distance; the camera
        # centre's error is where the camera is believed to be
        centre = oc.geo.inverse(T_cam_base)[:3, 3] - cam.T_world_cam[:3, 3]
        rows.append(
            dict(
                camera=cam.name,
                views=len(mono.used),
                rms_px=mono.rms_px,
                fx_rel_err=abs(e.fx - cam.fx) / cam.fx,
                k1_abs_err=abs(e.dist[0] - cam.dist[0]),
                base_views=len(det),
                base_rms_px=rms,
                trans_err_mm=1000 * t_err,
                centre_err_mm=1000 * float(np.linalg.norm(centre)),
                centre_err_along_axis_mm=1000 * float(centre @ cam.T_cam_world[2, :3]),
                rot_err_deg=r_err,
            )
        )
    return est, pd.DataFrame(rows).set_index("camera")


# ------------------------------------------------------------------ data
def render_sets(P, S) -> SimpleNamespace:
    """Training patches (random held-in cameras, training clips, a second person in a share
    ``train_p_second`` of the frames, limbs mixed across the training clips' frames with
    ``train_p_mix`` and joints turned by ``train_jitter_deg``); the validation and test
    frames come from :func:`.safety.start_renders`. ``scale_frac`` is the
    median over training people of the square root of the segment area over the crop side
    (the OKS scale the detector's expected OKS assumes)."""
    rng = np.random.default_rng(P.seed + 2)
    states = oc.random_states(
        rng,
        P.n_train_frames,
        S.split["train"],
        S.area,
        P.train_p_second,
        p_mix=P.train_p_mix,
        jitter_deg=P.train_jitter_deg,
    )
    cams = [[c] for c in train_cameras(P, S, P.n_train_frames, rng)]
    t0 = time.perf_counter()
    tr = oc.render_states(states, cams, "train", S.cfg, workers=P.workers)
    t_train = time.perf_counter() - t0
    people = [p for vs in tr for v in vs for p in v.people]
    patches = pn.Patches(
        np.stack([p.image for p in people]),
        np.stack([p.uv_img for p in people]),
        np.stack([p.v for p in people]),
    )
    side = np.array([S.cfg.pad * (p.box[2:] - p.box[:2]).max() for p in people])
    frac = float(np.median(np.sqrt([p.area for p in people]) / np.maximum(side, 1.0)))
    return SimpleNamespace(patches=patches, train_render_s=t_train, scale_frac=frac)


def records(views) -> pd.DataFrame:
    """One row per (frame, camera, person) seen: the truth the 2D scores need."""
    rows = []
    for f, vs in enumerate(views):
        for c, v in enumerate(vs):
            for p in v.people:
                rows.append(dict(frame=f, cam=c, pid=p.pid, pv=p))
    return pd.DataFrame(rows)


def train_detector(P, S, data) -> tuple[hr.PoseDetector, dict]:
    """The crop net trained for ``train_steps`` on the training patches, as a detector whose
    expected OKS uses the training renders' person scale (``data.scale_frac``)."""
    net, log = hr.train(data.patches, S.cfg, S.tc)
    return hr.PoseDetector(net, replace(S.cfg, scale_frac=data.scale_frac)), log


def detect(det: hr.PoseDetector, rec: pd.DataFrame, peaks: int = 0):
    """(N, 17, 4) image-pixel predictions (x, y, confidence, expected OKS) for every
    record's crop; with ``peaks`` > 0 also (N, 17, peaks, 3) each heat map's largest local
    maxima (image-pixel x, y and score, strongest first)."""
    crops = np.stack([p.image for p in rec.pv])
    pred, pk = det.predict_crops(crops, peaks) if peaks else (det.predict_crops(crops), None)
    for i, p in enumerate(rec.pv):
        Ai = pn.invert_affine(p.A)
        pred[i, :, :2] = pn.apply_affine(Ai, pred[i, :, :2])
        if pk is not None:
            pk[i, ..., :2] = pn.apply_affine(Ai, pk[i, ..., :2].reshape(-1, 2)).reshape(
                pk.shape[1:3] + (2,)
            )
    return pred if pk is None else (pred, pk)


# ------------------------------------------------------------------ 2D scores
def _coco(rec: pd.DataFrame):
    imgs, anns = [], []
    for i, p in enumerate(rec.pv):
        x0, y0, x1, y1 = p.box
        kp = np.column_stack([p.uv, p.v]).ravel().tolist()
        imgs.append({"id": i, "width": 1, "height": 1})
        anns.append(
            {
                "id": i + 1,
                "image_id": i,
                "category_id": 1,
                "keypoints": kp,
                "num_keypoints": int((p.v > 0).sum()),
                "area": p.area,
                "iscrowd": 0,
                "bbox": [x0, y0, x1 - x0 + 1, y1 - y0 + 1],
            }
        )
    return {
        "images": imgs,
        "annotations": anns,
        "categories": [
            {
                "id": 1,
                "name": "person",
                "keypoints": list(hu.COCO_NAMES),
                "skeleton": [[a + 1, b + 1] for a, b in hu.SKELETON],
            }
        ],
    }


# the segment each keypoint's PCK is measured against (indices of its two ends; -1: head)
_SEGMENT = {
    5: (5, 7),
    6: (6, 8),
    7: (5, 7),
    8: (6, 8),
    9: (7, 9),
    10: (8, 10),
    11: (11, 13),
    12: (12, 14),
    13: (11, 13),
    14: (12, 14),
    15: (13, 15),
    16: (14, 16),
}


def scores_2d(rec: pd.DataFrame, pred: np.ndarray) -> dict[str, float]:
    """OKS AP / AP50 / AP75 (pycocotools, COCO sigmas), PDJ@0.05, PCK@0.5 of the segment and
    PCKh@0.5 over the records (keypoints with a COCO flag > 0).

    ``pred`` (N, 17, 3 or 4): x, y, confidence and, when given, the detector's expected OKS;
    COCO AP ranks the people by the mean of the last column (pycocotools sorts detections
    by score)."""
    true = np.stack([p.uv for p in rec.pv])
    v = np.stack([p.v for p in rec.pv])
    err = km.pixel_errors(pred, true, v > 0)
    wh = np.stack([p.box[2:] - p.box[:2] + 1 for p in rec.pv])
    head = np.stack([np.linalg.norm(p.head[1] - p.head[0]) for p in rec.pv])
    seg = np.stack(
        [
            [
                np.linalg.norm(p.uv[_SEGMENT[k][0]] - p.uv[_SEGMENT[k][1]]) if k in _SEGMENT else h
                for k in range(hu.K)
            ]
            for p, h in zip(rec.pv, head, strict=True)
        ]
    )
    ok = np.isfinite(err)
    rank = pred[..., [0, 1, pred.shape[-1] - 1]]
    ap = km.oks_ap(_coco(rec), rank, list(range(len(rec))), hu.COCO_SIGMAS)
    return {
        **ap,
        "pdj_005": km.pdj(err, wh, 0.05),
        "pck_seg_05": float((err[ok] < 0.5 * seg[ok]).mean()),
        "pckh_05": float((err[ok] < 0.5 * np.broadcast_to(head[:, None], err.shape)[ok]).mean()),
        "err_median_px": float(np.nanmedian(err)),
        "err_mean_px": float(np.nanmean(err)),
    }


def per_camera(rec: pd.DataFrame, pred: np.ndarray, names) -> pd.DataFrame:
    return pd.DataFrame(
        [
            {
                "camera": names[c],
                "people": int((rec.cam == c).sum()),
                **scores_2d(rec[rec.cam == c], pred[(rec.cam == c).to_numpy()]),
            }
            for c in sorted(rec.cam.unique())
        ]
    ).set_index("camera")


def per_keypoint(rec: pd.DataFrame, pred: np.ndarray) -> pd.DataFrame:
    true = np.stack([p.uv for p in rec.pv])
    v = np.stack([p.v for p in rec.pv])
    return km.keypoint_table(km.pixel_errors(pred, true, v > 0), list(hu.COCO_NAMES))


def by_crowding(rec: pd.DataFrame, pred: np.ndarray) -> pd.DataFrame:
    """The 2D scores of the people alone in their view, beside another person's box, and
    overlapping it (part of their box inside the other's): how much the top-down crop
    suffers from a second body in it."""
    ov = np.zeros(len(rec))
    n = rec.groupby(["frame", "cam"]).pid.transform("size").to_numpy()
    for _, g in rec.groupby(["frame", "cam"]):
        if len(g) < 2:
            continue
        for i in g.index:
            a = g.pv[i].box
            for j in g.index:
                if j != i:
                    b = g.pv[j].box
                    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
                    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
                    ov[rec.index.get_loc(i)] = iw * ih / max((a[2] - a[0]) * (a[3] - a[1]), 1.0)
    groups = {"alone": n == 1, "two, apart": (n > 1) & (ov == 0), "two, overlapping": ov > 0}
    rows = []
    for name, m in groups.items():
        if m.any():
            s = scores_2d(rec[m], pred[m])
            rows.append(dict(people=name, n=int(m.sum()), **s))
    return pd.DataFrame(rows).set_index("people")


# ------------------------------------------------------------------ 3D
def people_3d(
    rec: pd.DataFrame, pred: np.ndarray, n_cams: int, peaks: np.ndarray | None = None
) -> list[SimpleNamespace]:
    """Per (frame, person): uv (C, 17, 2) and scores (C, 17) with NaN / 0 where a camera does
    not see the person, the truth (17, 3), v (C, 17) and hidden (C, 17); with ``peaks``
    (N, 17, M, 3, :func:`detect`) also peak_uv (C, 17, M, 2) and peak_score (C, 17, M)."""
    out = []
    for (f, pid), g in rec.groupby(["frame", "pid"]):
        uv = np.full((n_cams, hu.K, 2), np.nan)
        sc, v = np.zeros((n_cams, hu.K)), np.zeros((n_cams, hu.K), int)
        hid = np.zeros((n_cams, hu.K), bool)
        true_uv = np.full((n_cams, hu.K, 2), np.nan)
        M = 0 if peaks is None else peaks.shape[2]
        puv, psc = np.full((n_cams, hu.K, M, 2), np.nan), np.zeros((n_cams, hu.K, M))
        for i, row in zip(g.index, g.itertuples(), strict=True):
            j = rec.index.get_loc(i)
            uv[row.cam], sc[row.cam] = pred[j, :, :2], pred[j, :, 2]
            v[row.cam], hid[row.cam], true_uv[row.cam] = row.pv.v, row.pv.hidden, row.pv.uv
            if M:
                puv[row.cam], psc[row.cam] = peaks[j, ..., :2], peaks[j, ..., 2]
        out.append(
            SimpleNamespace(
                frame=f,
                pid=pid,
                uv=uv,
                score=sc,
                v=v,
                hidden=hid,
                true_uv=true_uv,
                P=g.pv.iloc[0].P,
                peak_uv=puv if M else None,
                peak_score=psc if M else None,
            )
        )
    return out


#: the triangulation methods: every detection, equal weights (``linear``); score-weighted,
#: scores below a threshold left out while two views remain and the worst camera dropped
#: past a reprojection threshold (``top1``, each heat map's strongest peak); each view's
#: peaks chosen by their agreement in 3D (``robust``: ``triangulation.triangulate_peaks``
#: over the heat maps' strongest local maxima, ``top1`` where no pair of peaks agrees); the
#: robust observations, then Gauss-Newton on their score-weighted reprojection error
#: (``refined``)
METHODS = ("linear", "top1", "robust", "refined")


def triangulate(cams, person, subset, method: str, max_reproj_px: float, min_score: float):
    """(N, 3) a person's keypoints (or :func:`stack_people`'s) from the cameras in
    ``subset`` by ``method`` (``robust`` and ``refined`` are ``top1`` for a person without
    peaks)."""
    idx = list(subset)
    cs = [cams[i] for i in idx]
    uv, sc = person.uv[idx], person.score[idx]
    if method == "linear":
        return tri.triangulate_dlt(cs, uv, np.isfinite(uv).all(-1).astype(float))
    if method not in METHODS:
        raise ValueError(f"unknown triangulation method {method!r}; known: {METHODS}")
    X, used = tri.triangulate_robust(cs, uv, sc, min_score, max_reproj_px, keep_two=True)
    obs, w = uv, np.where(used, sc, 0.0)
    if method != "top1" and getattr(person, "peak_uv", None) is not None:
        Xp, uvp, wp = tri.triangulate_peaks(
            cs, person.peak_uv[idx], person.peak_score[idx], max_reproj_px, min_score
        )
        agree = np.isfinite(Xp).all(-1)
        X = np.where(agree[:, None], Xp, X)
        obs = np.where(agree[None, :, None], uvp, uv)
        w = np.where(agree[None], wp, w)
    if method == "refined":
        X = tri.refine_points(cs, X, obs, w)
    return X


def stack_people(people) -> SimpleNamespace:
    """The people of :func:`people_3d` as one person of P * 17 points (person-major): the
    triangulators treat points independently, so one call solves every person at once."""

    def cat(name, axis=1):
        vals = [getattr(p, name) for p in people]
        return None if vals[0] is None else np.concatenate(vals, axis)

    return SimpleNamespace(
        uv=cat("uv"),
        score=cat("score"),
        peak_uv=cat("peak_uv"),
        peak_score=cat("peak_score"),
        P=np.concatenate([p.P for p in people]),
    )


def triangulate_all(cams, people, subset, method, max_reproj_px, min_score) -> np.ndarray:
    """(P, 17, 3) every person's keypoints (:func:`triangulate` on :func:`stack_people`)."""
    X = triangulate(cams, stack_people(people), subset, method, max_reproj_px, min_score)
    return X.reshape(len(people), hu.K, 3)


def mpjpe_table(
    cams, people, method: str, max_reproj_px: float, min_score: float, sizes=None
) -> pd.DataFrame:
    """MPJPE (mm) for every subset of 2..C cameras (or of the counts in ``sizes``), one row
    per subset."""
    rows = []
    C = len(cams)
    T = np.stack([p.P for p in people])
    for n in sizes or range(2, C + 1):
        for sub in itertools.combinations(range(C), n):
            X = triangulate_all(cams, people, sub, method, max_reproj_px, min_score)
            rows.append(
                dict(
                    cams=n,
                    subset="".join(map(str, sub)),
                    mpjpe_mm=tri.mpjpe_mm(X, T),
                    valid=float(np.isfinite(X).all(-1).mean()),
                )
            )
    return pd.DataFrame(rows)


def choose_robust(P, cams, people) -> tuple[float, float, pd.DataFrame]:
    """The robust variant's reprojection threshold (``reproj_ladder_px``) and score threshold
    (``score_ladder``) with the lowest MPJPE on the validation frames, averaged over the
    camera counts 2..C (each the mean over its subsets): a threshold that suits four
    cameras can fail two (a weak peak that agrees with one other view by chance)."""
    grid = [(r, m) for m in P.score_ladder for r in P.reproj_ladder_px]
    rows = []
    for r, m in grid:
        by_n = mpjpe_table(cams, people, "robust", r, m).groupby("cams").mpjpe_mm.mean()
        rows.append(
            dict(
                max_reproj_px=r,
                min_score=m,
                mpjpe_mm=float(by_n.mean()),
                **{f"mpjpe_mm_{n}cams": float(v) for n, v in by_n.items()},
            )
        )
    t = pd.DataFrame(rows)
    if not t.mpjpe_mm.notna().any():
        raise ValueError(
            "no validation keypoint was triangulated: every detection scored below every "
            f"score_ladder value ({P.score_ladder})"
        )
    best = t.loc[t.mpjpe_mm.idxmin()]
    return float(best.max_reproj_px), float(best.min_score), t


def occluded_mpjpe(cams, people, max_reproj_px, min_score) -> dict[str, float]:
    """MPJPE over keypoints another body hides in at least one camera, and over those seen
    (COCO flag 2) by fewer than two cameras: seed 001's claim of partial visibility."""
    X = triangulate_all(cams, people, range(len(cams)), "robust", max_reproj_px, min_score)
    T = np.stack([p.P for p in people])
    hid = np.stack([p.hidden.any(0) for p in people])
    few = np.stack([(p.v == 2).sum(0) < 2 for p in people])
    return {
        "mpjpe_mm_occluded": tri.mpjpe_mm(X, T, hid),
        "mpjpe_mm_seen_by_fewer_than_2": tri.mpjpe_mm(X, T, few),
        "occluded_keypoint_frac": float(hid.mean()),
    }


def noise_table(P, cams, people, rng) -> pd.DataFrame:
    """MPJPE (mm, all cameras, linear) from the true projections plus Gaussian pixel noise."""
    rows = []
    T = np.stack([p.P for p in people])
    for s in P.noise_ladder_px:
        X = np.stack(
            [
                tri.triangulate_dlt(cams, p.true_uv + rng.normal(0, s, p.true_uv.shape))
                for p in people
            ]
        )
        rows.append(dict(noise_px=s, mpjpe_mm=tri.mpjpe_mm(X, T)))
    return pd.DataFrame(rows)
