"""Stage glue of notebook 09_keypoint_discovery: seed 003's SparKey on rendered objects.

Setup from params, the data (object views, copy-paste composites, view pairs), the trainings
(the segmenter beside the keypoint nets, ``train_workers`` processes at a time), the
segmenter's decoding chosen on validation composites and its COCO scores, the keypoint
trainings (Table 8's run over ``kp_seeds`` seeds and the ablations of Tables 4-6 and
occlusion, each ablation set beside the seeds' spread), the classical baseline, the figures
and the metrics.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
import torch

from .. import copypaste as cp
from .. import keypointnet as kn
from .. import parallel as par
from .. import params
from .. import segmenter as sg
from ..kp_baseline import BaselineConfig, lift, relative_pose

# the keypoint trainings: name -> changes to Table 8's run (seed 003 Tables 4-6, section 4.5)
ABLATIONS = {
    "table8": {},
    "no_depth": {"depth": 0.0},
    "no_sep": {"sep": 0.0},
    "pose2": {"pose": 2.0},
    "noise_small": {"noise": "noise_small"},
    "occlusion_aug": {"occlusion": True},
}


@dataclass
class Setup:
    P: object
    seg_names: list[str]
    kp_names: list[str]
    kp_cls: list[int]  # index of each keypoint class among seg_names
    renderer: cp.ObjectRenderer
    rng: np.random.Generator


def setup(P) -> Setup:
    """Object lists from params and one renderer for every object (keypoint classes must be
    among the segmentation classes)."""
    seg = list(P.seg_classes)
    kp = list(P.kp_classes)
    missing = [k for k in kp if k not in seg]
    if missing:
        raise ValueError(f"kp_classes {missing} are not in seg_classes {seg}")
    bad = [k for k in list(P.seg_scores) if k not in sg.SCORES]
    if bad:
        raise ValueError(f"seg_scores {bad}: each must be one of {sg.SCORES}")
    r = cp.ObjectRenderer(seg, P.diameter_m, P.image_px, P.fov_deg)
    return Setup(P, seg, kp, [seg.index(k) for k in kp], r, np.random.default_rng(P.seed))


def _pose(S: Setup, rng) -> tuple[np.ndarray, np.ndarray]:
    P = S.P
    return cp.sample_pair(
        rng, P.camera_radius_m, (P.elevation_min_deg, P.elevation_max_deg), P.max_dazimuth_deg
    )


def render_views(S: Setup, per_class: int, rng) -> list[cp.View]:
    """``per_class`` single-object views of every segmentation class."""
    return [
        S.renderer.render(c, _pose(S, rng)[0], rng)
        for c in range(len(S.seg_names))
        for _ in range(per_class)
    ]


def render_pairs(S: Setup, per_class: int, rng) -> list[tuple[cp.View, cp.View]]:
    """``per_class`` (L, R) pairs of every keypoint class; each view has its own backdrop."""
    out = []
    for c in S.kp_cls:
        for _ in range(per_class):
            T_l, T_r = _pose(S, rng)
            out.append((S.renderer.render(c, T_l, rng), S.renderer.render(c, T_r, rng)))
    return out


def copy_paste(S: Setup, views: list[cp.View], n_images: int, rng) -> list[cp.Composite]:
    """``n_images`` composites of 1 to ``cp_max_instances`` views drawn from ``views``."""
    P = S.P
    out = []
    for _ in range(n_images):
        k = int(rng.integers(1, P.cp_max_instances + 1))
        idx = rng.choice(len(views), size=k, replace=False)
        out.append(
            cp.composite(
                [views[i] for i in idx], rng, (P.cp_scale_min, P.cp_scale_max), P.cp_min_area_px
            )
        )
    return out


def segmenter_job(S: Setup, comps: list[cp.Composite]) -> dict:
    """The keyword arguments of :func:`kpwork.segmenter.train` on ``comps``."""
    P = S.P
    T = [sg.targets(c.masks, c.classes, c.rgb.shape[:2], P.seg_sigma_px) for c in comps]
    arrays = (np.stack([c.rgb for c in comps]), *(np.stack([t[i] for t in T]) for i in range(3)))
    return dict(
        zip(("images", "sem", "heat", "off"), arrays, strict=True),
        n_classes=len(S.seg_names),
        steps=P.seg_steps,
        batch=P.seg_batch,
        lr=P.seg_lr,
        seed=P.seed,
        threads=P.train_threads,
        w_heat=P.seg_heat_weight,
        w_offset=1.0,
        widths=P.seg_widths,
    )


def _train_job(job: tuple):
    """One training of :func:`train_all`, in whichever process runs it."""
    kind, arg = job
    if kind == "segmenter":
        return sg.train(**arg)
    return kn.train(*arg)


def kp_runs(P) -> dict[str, tuple[dict, int]]:
    """Every keypoint training: name -> (changes to Table 8's run, seed). ``table8`` and
    ``table8_seedN`` are Table 8's run from ``kp_seeds`` seeds, the spread every ablation
    (at the first seed) is set beside."""
    runs = {"table8": ({}, P.seed)}
    runs.update({f"table8_seed{k}": ({}, P.seed + k) for k in range(1, P.kp_seeds)})
    runs.update({n: (ch, P.seed) for n, ch in ABLATIONS.items() if n != "table8"})
    return runs


def train_all(
    S: Setup, comps: list[cp.Composite], ps: kn.PairSet
) -> tuple[sg.TrainResult, dict[str, kn.TrainResult]]:
    """The segmenter on ``comps`` and every keypoint training (:func:`kp_runs`) on ``ps``,
    ``train_workers`` processes at a time (each training on ``train_threads`` threads from its
    own seed, so the nets do not depend on the worker count)."""
    runs = kp_runs(S.P)
    jobs = [("segmenter", segmenter_job(S, comps))]
    jobs += [("kp", kp_job(S, ps, ch, seed)) for ch, seed in runs.values()]
    out = par.map_ordered(_train_job, jobs, workers=S.P.train_workers)
    return out[0], dict(zip(runs, out[1:], strict=True))


def decoding_table(
    S: Setup, net: sg.SegNet, comps: list[cp.Composite]
) -> tuple[pd.DataFrame, float, str, bool]:
    """COCO segm and bbox AP of every (flip, score, vote threshold), the net's output with and
    without its mirrored pass (:func:`kpwork.segmenter.outputs`) and ``seg_scores`` by
    ``seg_vote_threshs``, on the validation composites ``comps``; the chosen triple is the
    highest segm AP (the first such in the ladder's order, the plain pass first)."""
    P = S.P
    images = np.stack([c.rgb for c in comps])
    rows = []
    for flip in (False, True):
        out = sg.outputs(net, images, flip=flip)
        for score in list(P.seg_scores):
            for th in list(P.seg_vote_threshs):
                pred = [
                    sg.group(o, net.n_classes, th, P.seg_nms_px, P.cp_min_area_px, score)
                    for o in out
                ]
                sc = coco_scores(S, [c.masks for c in comps], [c.classes for c in comps], pred)
                rows.append(
                    {
                        "flip": flip,
                        "score": score,
                        "vote_thresh": th,
                        "segm_ap": sc["segm"]["ap"],
                        "bbox_ap": sc["bbox"]["ap"],
                        "instances": sum(len(p.masks) for p in pred),
                    }
                )
    tab = pd.DataFrame(rows)
    best = tab.iloc[int(np.argmax(tab["segm_ap"].to_numpy()))]
    return (
        tab.set_index(["flip", "score", "vote_thresh"]),
        float(best["vote_thresh"]),
        best["score"],
        bool(best["flip"]),
    )


def segment(
    S: Setup, net: sg.SegNet, images: np.ndarray, vote_thresh: float, score: str, flip: bool
) -> list[sg.Instances]:
    P = S.P
    return sg.predict(net, images, vote_thresh, P.seg_nms_px, P.cp_min_area_px, score, flip=flip)


def coco_scores(
    S: Setup, masks: list[np.ndarray], classes: list[np.ndarray], pred: list[sg.Instances]
) -> dict[str, dict[str, float]]:
    """COCOeval's summary for ``segm`` and ``bbox`` of predictions against the truth."""
    gt = cp.coco_ground_truth(masks, classes, S.seg_names, (S.P.image_px, S.P.image_px))
    res = [r for i, p in enumerate(pred) for r in cp.coco_results(i, p.masks, p.classes, p.scores)]
    return {k: cp.coco_evaluate(gt, res, k) for k in ("segm", "bbox")}


def coco_table(
    scores: dict[str, dict[str, float]], seed_tables: dict[str, list[float]]
) -> pd.DataFrame:
    """COCO summary rows beside seed 003's Tables 2 (bbox) and 3 (segm)."""
    rows = []
    for i, name in enumerate(cp.COCO_STAT_NAMES):
        rows.append(
            {
                "metric": name,
                "bbox": scores["bbox"][name],
                "bbox seed 003": seed_tables["bbox"][i],
                "segm": scores["segm"][name],
                "segm seed 003": seed_tables["segm"][i],
            }
        )
    return pd.DataFrame(rows).set_index("metric")


# seed 003 Tables 2 and 3, in COCO_STAT_NAMES order
SEED_COCO = {
    "bbox": [0.844, 0.977, 0.916, 0.256, 0.726, 0.901, 0.239, 0.864, 0.866, 0.307, 0.733, 0.925],
    "segm": [0.846, 0.966, 0.907, 0.145, 0.678, 0.909, 0.239, 0.867, 0.868, 0.227, 0.720, 0.929],
}


def pair_set(S: Setup, pairs, masks=None) -> kn.PairSet:
    """The keypoint net's pairs; ``masks`` (per pair, two (H, W) bool) replaces the renders'
    object masks (the segmenter's, at run time)."""
    if masks is not None:
        pairs = [
            tuple(replace(v, mask=m) for v, m in zip(p, ms, strict=True))
            for p, ms in zip(pairs, masks, strict=True)
        ]
    ps = kn.pair_set(pairs, S.P.kp_input_px, S.P.diameter_m / 2, S.P.kp_crop_margin)
    ps.cls = np.array([S.kp_cls.index(int(c)) for c in ps.cls], np.int64)
    return ps


def every(ps: kn.PairSet, k: int) -> kn.PairSet:
    """Every ``k``-th pair of ``ps`` (a sample of the training pairs to score a net on)."""
    return kn.PairSet(**{f: getattr(ps, f)[::k] for f in kn.PairSet.__dataclass_fields__})


def loss_config(P, changes: dict) -> kn.LossConfig:
    cfg = params.build(kn.LossConfig, P)
    ch = {k: v for k, v in changes.items() if k != "occlusion"}
    if ch.get("noise") == "noise_small":
        ch["noise"] = P.pose_noise_small
    return replace(cfg, **ch)


def kp_job(S: Setup, ps: kn.PairSet, changes: dict, seed: int) -> tuple:
    """The arguments of :func:`kpwork.keypointnet.train`: Table 8's run with ``changes`` (an
    entry of :data:`ABLATIONS`) from ``seed``."""
    P = S.P
    cfg = params.build(
        kn.TrainConfig,
        P,
        seed=seed,
        occlusion_rate=P.occlusion_rate if changes.get("occlusion") else 0.0,
        loss=loss_config(P, changes),
    )
    return (ps, S.renderer.K, P.image_px, P.n_kp, len(S.kp_names), cfg)


def evaluate_runs(
    S: Setup, runs: dict[str, kn.TrainResult], ps: kn.PairSet
) -> dict[str, dict[str, np.ndarray]]:
    """:func:`kpwork.keypointnet.evaluate` of every run on ``ps`` with its own loss config."""
    P = S.P
    changes = {n: ch for n, (ch, _) in kp_runs(P).items()}
    return {
        n: kn.evaluate(r.net, ps, S.renderer.K, P.image_px, loss_config(P, changes[n]))
        for n, r in runs.items()
    }


def occluded(ps: kn.PairSet, seed: int) -> kn.PairSet:
    """``ps`` with a quarter of every object blanked (the augmentation at rate 1, fixed seed):
    the occluded evaluation pairs."""
    x = torch.from_numpy(ps.images).float()  # (N, 2, S, S, 3)
    N, _, Sz = x.shape[:3]
    flat = x.reshape(N * 2, Sz, Sz, 3).permute(0, 3, 1, 2)
    blank = kn.occlude(flat, flat.amax(1) > 0, np.random.default_rng(seed), 1.0)
    imgs = blank.permute(0, 2, 3, 1).reshape(ps.images.shape).numpy().astype(np.uint8)
    return replace(ps, images=imgs)


def summarise(name: str, res: kn.TrainResult, ev: dict, tol_m: float) -> dict:
    """One row of the ablation table: validation figures and the training losses (the depth
    term's mean over the first tenth of the logged steps and over the last three)."""
    h = pd.DataFrame(res.history)
    last = h.tail(3).mean()
    early = h.head(max(1, len(h) // 10)).mean()
    return {
        "run": name,
        "rot_err_deg_median": float(np.median(ev["rot_err_deg"])),
        "consistency_px_median": float(np.median(ev["consistency_px"])),
        "distinct_keypoints": float(np.median([kn.distinct_count(x, tol_m) for x in ev["X_l"]])),
        "val_con": float(ev["loss_con"].mean()),
        "val_pose": float(ev["loss_pose"].mean()),
        "val_sep": float(ev["loss_sep"].mean()),
        "val_depth": float(ev["loss_depth"].mean()),
        "train_depth_early": float(early["depth"]),
        "train_depth_final": float(last["depth"]),
        "train_sep_final": float(last["sep"]),
        "nonfinite_steps": res.nonfinite_steps,
        "train_s": res.train_s,
    }


SPREAD_COLUMNS = ("rot_err_deg_median", "val_pose", "val_con", "distinct_keypoints")


def against_seeds(table: pd.DataFrame, seeds: list[str], z: float = 2.0) -> pd.DataFrame:
    """Each row's difference from the mean of Table 8's ``seeds`` rows in
    :data:`SPREAD_COLUMNS`, and whether it lies beyond ``z`` sample standard deviations of
    those seeds (``beyond``) or inside them (``within``); the seeds' own rows are ``seed``."""
    ref = table.loc[seeds, list(SPREAD_COLUMNS)]
    mean, sd = ref.mean(), ref.std(ddof=1) if len(seeds) > 1 else ref.mean() * np.nan
    out = pd.DataFrame(index=table.index)
    for c in SPREAD_COLUMNS:
        d = table[c] - mean[c]
        out[f"{c} - seeds"] = d
        verdict = np.where(np.abs(d) > z * sd[c], "beyond", "within")
        if not np.isfinite(sd[c]):
            verdict = np.full(len(d), "no spread")
        out[f"{c} vs spread"] = np.where(table.index.isin(seeds), "seed", verdict)
    return out


def baseline(S: Setup, pairs) -> np.ndarray:
    """Rotation error (deg) of the ORB + depth + RANSAC baseline per pair; NaN where it finds
    no transform."""
    P = S.P
    cfg = params.build(BaselineConfig, P, seed=P.seed)
    out = []
    for vl, vr in pairs:
        R, _ = relative_pose(
            vl.rgb, vl.depth, vl.mask, vr.rgb, vr.depth, vr.mask, S.renderer.K, cfg
        )
        T_r_l = np.linalg.inv(vr.T_world_cam) @ vl.T_world_cam
        out.append(np.nan if R is None else rotation_error_deg(R, T_r_l))
    return np.array(out)


def rotation_error_deg(R: np.ndarray, T_r_l: np.ndarray) -> float:
    """Angle (deg) between the rotation ``R`` and ``T_r_l``'s."""
    c = np.clip((np.trace(R.T @ T_r_l[:3, :3]) - 1) / 2, -1, 1)
    return float(np.degrees(np.arccos(c)))


def sensor_depth_study(S: Setup, pairs, ev: dict) -> dict[str, np.ndarray]:
    """The keypoints' pixels lifted with each view's depth image instead of the net's depth
    (what the baseline reads): per pair the Procrustes rotation error (deg; 180 where fewer
    than three keypoints land on the object) and the median |z_net - z_depth| (m) of the
    keypoints that land on it in both views."""
    K = S.renderer.K
    rot, dz = [], []
    for (vl, vr), ul, ur, Xl in zip(pairs, ev["uv_l"], ev["uv_r"], ev["X_l"], strict=True):
        Pl, Pr = lift(ul, vl.depth, K), lift(ur, vr.depth, K)
        far = 2 * S.P.camera_radius_m
        ok = (Pl[:, 2] < far) & (Pr[:, 2] < far)
        dz.append(float(np.median(np.abs(Xl[ok, 2] - Pl[ok, 2]))) if ok.any() else np.nan)
        if ok.sum() < 3:
            rot.append(180.0)
            continue
        R, _ = kn.procrustes(torch.from_numpy(Pl[ok][None]), torch.from_numpy(Pr[ok][None]))
        T_r_l = np.linalg.inv(vr.T_world_cam) @ vl.T_world_cam
        rot.append(rotation_error_deg(R[0].numpy(), T_r_l))
    return {"rot_err_deg": np.array(rot), "z_err_m": np.array(dz)}


def identity_error_deg(ps: kn.PairSet) -> np.ndarray:
    """Per pair, the rotation error (deg) of answering "no rotation" (R = I): the true
    relative rotation's angle, the level a net that has learnt no pose stays at."""
    return np.array([rotation_error_deg(np.eye(3), T) for T in ps.T_R_L])


def oracle_study(S: Setup, pairs, ps: kn.PairSet, seed: int) -> np.ndarray:
    """The read-out's oracle (it reads the true pose and depth, which no method has): per pair,
    ``n_kp`` object pixels of L seen in R (drawn with ``seed``), lifted with L's depth image and
    moved by the true ``T_R_L``, written as keypoint maps in each view's crop
    (:func:`kpwork.keypointnet.maps_at`) and read back by the same code that reads the net's
    maps, then Procrustes: rotation error (deg). Near 0 when the geometry of crops, intrinsics
    and frames is right."""
    K, n, cells = S.renderer.K, S.P.n_kp, S.P.kp_input_px // kn.STRIDE
    rng = np.random.default_rng(seed)
    Kt = torch.as_tensor(K, dtype=torch.float32)
    out = []
    for (vl, vr), T, box in zip(pairs, ps.T_R_L, ps.boxes, strict=True):
        ys, xs = np.nonzero(vl.mask)
        P_l = lift(np.stack([xs, ys], 1).astype(float), vl.depth, K)
        P_r = P_l @ T[:3, :3].T + T[:3, 3]
        uv_r = P_r[:, :2] / P_r[:, 2:] * K[0, 0] + K[0, 2]
        seen = np.abs(lift(uv_r, vr.depth, K)[:, 2] - P_r[:, 2]) < 0.005
        idx = rng.choice(np.flatnonzero(seen), n, replace=False)
        X = []
        for P_, b in ((P_l[idx], box[0]), (P_r[idx], box[1])):
            uv = P_[:, :2] / P_[:, 2:] * K[0, 0] + K[0, 2]
            logits, depth = kn.maps_at(uv[None], P_[None, :, 2], b[None], cells)
            X.append(kn.keypoints(logits, depth, Kt, S.P.image_px, torch.from_numpy(b[None])).X)
        R, _ = kn.procrustes(X[0].double(), X[1].double())
        out.append(rotation_error_deg(R[0].numpy(), T))
    return np.array(out)


def pair_masks_from_segmenter(
    pred_l: list[sg.Instances], pred_r: list[sg.Instances], shape: tuple[int, int]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per pair, each view's best-scoring predicted mask (an empty one where none)."""

    def best(p):
        return p.masks[int(np.argmax(p.scores))] if len(p.masks) else np.zeros(shape, bool)

    return [(best(a), best(b)) for a, b in zip(pred_l, pred_r, strict=True)]


# ---------------------------------------------------------------------- figures
def overlay(rgb: np.ndarray, masks: np.ndarray, seed: int = 0) -> np.ndarray:
    """``rgb`` with each of the (n, H, W) masks tinted in its own colour."""
    colours = np.random.default_rng(seed).uniform(0, 255, (max(len(masks), 1), 3))
    out = rgb.astype(float)
    for m, c in zip(masks, colours, strict=False):
        out[m] = 0.45 * out[m] + 0.55 * c
    return out.astype(np.uint8)


def keypoint_figure(pairs, uv_l: np.ndarray, uv_r: np.ndarray, names: list[str], n: int):
    """The first ``n`` pairs with their keypoints, one colour per keypoint index."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, n, figsize=(2 * n, 4.2), squeeze=False)
    K = uv_l.shape[1]
    col = plt.cm.tab10(np.arange(K) % 10)
    for j in range(n):
        for i, (v, uv) in enumerate(((pairs[j][0], uv_l[j]), (pairs[j][1], uv_r[j]))):
            ax = axes[i, j]
            ax.imshow(v.rgb)
            ax.scatter(uv[:, 0], uv[:, 1], c=col, s=18, edgecolors="k", linewidths=0.5)
            ax.axis("off")
        axes[0, j].set_title(names[j], fontsize=8)
    fig.tight_layout()
    return fig


def loss_curves(histories: dict[str, list[dict]], terms: list[str]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(terms), figsize=(3.2 * len(terms), 3), squeeze=False)
    for ax, t in zip(axes[0], terms, strict=True):
        for name, h in histories.items():
            df = pd.DataFrame(h)
            ax.plot(df.step, df[t], label=name)
        ax.set_yscale("log")
        ax.set_title(t, fontsize=9)
        ax.set_xlabel("step")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig
