"""Notebook 02 (synthetic pairs): its setup from params, the datasets' generation, figures,
tables and metrics.

Generation itself is :mod:`kpwork.datasets`; the figures and tables read the dataset folder
and its manifest, and recompute nothing.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from .. import datasets as ds
from .. import params
from ..camera import Camera
from ..datasets import SPLITS, GenConfig, marker_table, read_gray, read_rgb
from ..fileio import resolve
from ..robots import RobotSpec, load_spec


def setup(P) -> tuple[Camera, Camera, dict[str, RobotSpec]]:
    """(true camera, calibrated camera, {robot: spec}) of notebook 02's params: the cameras
    stage 01 wrote to ``camera_dir``, the robots of ``robots`` in their order."""
    cam_dir = resolve(P.camera_dir)
    cam_true = Camera.load(cam_dir / "camera_true.json")
    cam_cal = Camera.load(cam_dir / "camera.json")
    return cam_true, cam_cal, {r: load_spec(r) for r in P.robots}


def marker_placements(specs: dict[str, RobotSpec]):
    """One row per (robot, marker): its link, ArUco id, side (mm) and offset in the link (mm)."""
    import pandas as pd

    return pd.DataFrame(
        [
            {
                "robot": r,
                "marker": m.name,
                "link": m.link,
                "aruco_id": m.aruco_id,
                "side_mm": 1e3 * m.side_m,
                "offset_in_link_mm": np.round(1e3 * m.T_link_marker[:3, 3], 1),
            }
            for r, s in specs.items()
            for m in s.markers
        ]
    )


def annotated_pair(path: str | Path, split: str, rec: dict) -> list[np.ndarray]:
    """Three images of one record: marker image with labels (green dot = detected centre, red
    box = the seed-000 box, blue cross = true projection), the mask over it, the clean image."""
    path = Path(path)
    name = f"{rec['id']:06d}.png"
    mk_img = read_rgb(path / split / "markers" / name)
    clean = read_rgb(path / split / "clean" / name)
    mask = read_gray(path / split / "mask" / name, "mask")
    lab = mk_img.copy()
    label = json.loads((path / split / "labels" / f"{rec['id']:06d}.json").read_text())
    for box, (kp,) in zip(label["bboxes"], label["keypoints"], strict=True):
        if kp[2] == 0:
            continue
        x0, y0, x1, y1 = (int(round(v)) for v in box)
        cv2.rectangle(lab, (x0, y0), (x1, y1), (220, 40, 40), 1)
        cv2.circle(lab, (int(round(kp[0])), int(round(kp[1]))), 2, (40, 220, 40), -1)
    for m in rec["markers"]:
        u, v = (int(round(c)) for c in m["uv_true"])
        cv2.drawMarker(lab, (u, v), (40, 80, 255), cv2.MARKER_CROSS, 7, 1)
    over = mk_img.copy()
    over[mask > 0] = (0.5 * over[mask > 0] + [0, 0, 127]).astype(np.uint8)
    return [lab, over, clean]


def label_error_figure(df):
    """Histogram of the label error per robot, and error against the marker's apparent size."""
    import matplotlib.pyplot as plt

    det = df[df.detected]
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    bins = np.linspace(0, max(0.8, float(det.err_px.max())), 40)
    for robot, g in det.groupby("robot"):
        axes[0].hist(g.err_px, bins=bins, alpha=0.6, label=f"{robot} (supersampled window)")
        axes[0].hist(g.err_1x_px, bins=bins, histtype="step", lw=1.2, label=f"{robot} (1x image)")
    axes[0].set_xlabel("label error (px): detected centre vs true projection")
    axes[0].set_ylabel("markers")
    axes[0].legend(fontsize=7)
    for robot, g in det.groupby("robot"):
        axes[1].scatter(g.side_px, g.err_px, s=3, alpha=0.4, label=robot)
    axes[1].set_xlabel("projected marker side (px)")
    axes[1].set_ylabel("label error (px)")
    axes[1].legend(fontsize=7)
    axes[2].hist(det.corner_mean_offset_px, bins=40, color="gray")
    axes[2].set_xlabel("|mean of corners - diagonal intersection| (px)")
    axes[2].set_ylabel("markers")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def detection_figure(df, min_side_px: float, max_normal_deg: float):
    """Detection rate against apparent size and against the normal's angle to the camera axis."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4))
    for ax, col, edges, bar, xl in [
        (axes[0], "side_px", np.arange(0, 64, 4), min_side_px, "projected marker side (px)"),
        (
            axes[1],
            "normal_deg",
            np.arange(0, 91, 7.5),
            max_normal_deg,
            "marker normal to camera axis (deg)",
        ),
    ]:
        for robot, g in df[df.visible_frac >= 0.999].groupby("robot"):
            b = np.digitize(g[col], edges)
            rate = g.groupby(b).detected.mean()
            ax.plot(
                edges[np.clip(rate.index - 1, 0, len(edges) - 1)] + np.diff(edges)[0] / 2,
                rate.values,
                "o-",
                label=robot,
            )
        ax.axvline(bar, color="k", ls="--", lw=0.8)
        ax.set_xlabel(xl)
        ax.set_ylabel("detected fraction (unoccluded)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def coverage_figure(mans: dict, width: int, height: int):
    """Where the keypoints fall in the image, per robot: training (dots), the spread-out
    evaluation set (circles), the trajectory (line)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(mans), figsize=(6.5 * len(mans), 4.2), squeeze=False)
    for ax, (robot, man) in zip(axes[0], mans.items(), strict=True):
        names = man["keypoint_names"]
        for k, n in enumerate(names):
            tr = np.array([r["markers"][k]["uv_true"] for r in man["images"].get("train", [])])
            if len(tr):
                ax.scatter(tr[:, 0], tr[:, 1], s=1, alpha=0.25, color=f"C{k}", label=n)
            ev = np.array([r["markers"][k]["uv_true"] for r in man["images"].get("eval", [])])
            if len(ev):
                ax.scatter(ev[:, 0], ev[:, 1], s=30, facecolors="none", edgecolors=f"C{k}")
            tj = np.array([r["markers"][k]["uv_true"] for r in man["images"].get("trajectory", [])])
            if len(tj):
                ax.plot(tj[:, 0], tj[:, 1], "-", color=f"C{k}", lw=0.8)
        ax.set_xlim(0, width)
        ax.set_ylim(height, 0)
        ax.set_aspect("equal")
        ax.set_title(f"{robot}: train (dots), eval (circles), trajectory (lines)", fontsize=9)
        ax.legend(fontsize=7, markerscale=6, loc="lower right")
    fig.tight_layout()
    return fig


def summary_table(df):
    """Per robot and marker: count, detection, label error statistics (pandas)."""
    det = df[df.detected]
    g = df.groupby(["robot", "marker"])
    out = g.agg(
        markers=("detected", "size"),
        detected=("detected", "mean"),
        eligible=("eligible", "mean"),
        side_px=("side_px", "mean"),
    )
    e = det.groupby(["robot", "marker"]).err_px
    out["err_mean_px"] = e.mean()
    out["err_p99_px"] = e.quantile(0.99)
    out["err_1x_mean_px"] = det.groupby(["robot", "marker"]).err_1x_px.mean()
    return out.round(3)


def generate_all(
    P, specs: dict[str, RobotSpec], cam_true: Camera, cam_cal: Camera, progress: bool = True
) -> tuple[dict[str, ds.Generated], dict[str, dict]]:
    """Each robot's dataset generated (or reused) into ``<out_root>/<robot>``, in order, and
    its manifest (checked against its files); one line per robot printed."""
    gens, mans = {}, {}
    for r, spec in specs.items():
        g = ds.generate(
            spec,
            config_from_params(P, r),
            cam_true,
            cam_cal,
            resolve(P.out_root) / r,
            workers=P.workers,
            overwrite=P.overwrite,
            progress=progress,
        )
        gens[r], mans[r] = g, ds.load_manifest(g.path)
        t = g.timing
        print(
            f"{r}: {g.n_pairs} pairs in {g.path}",
            "(reused; timing of the run that made it)" if g.reused else "",
            f"{t.get('pairs', 0)} rendered in {t.get('wall_s', 0):.1f} s on "
            f"{t.get('workers')} workers",
        )
    return gens, mans


def pair_panels(path: str | Path, man: dict, robot: str, n_show: int):
    """(images, titles) of :func:`annotated_pair` for the first ``n_show // 2`` training and
    the first ``n_show - n_show // 2`` test records, three panels each."""
    recs = man["images"]["train"][: n_show // 2] + man["images"]["test"][: n_show - n_show // 2]
    imgs, titles = [], []
    for rec in recs:
        imgs += annotated_pair(path, rec["split"], rec)
        titles += [f"{robot} {rec['split']} {rec['id']}: labels", "mask", "clean"]
    return imgs, titles


def benchmarks(P, specs: dict[str, RobotSpec], cam_true: Camera, cam_cal: Camera) -> dict:
    """Per robot, :func:`kpwork.datasets.benchmark` of ``bench_pairs`` fresh pairs."""
    return {
        r: ds.benchmark(spec, config_from_params(P, r), cam_true, cam_cal, P.bench_pairs, P.workers)
        for r, spec in specs.items()
    }


def check_integrity(gens: dict[str, ds.Generated]) -> None:
    """Every file of every dataset re-read against its manifest; DatasetError naming the
    files that differ."""
    bad = {r: ds.verify(g.path) for r, g in gens.items()}
    if any(bad.values()):
        raise ds.DatasetError(f"files differ from their manifest: {bad}")


LABELLED = ("train", "val", "test", "eval", "trajectory")


def config_from_params(P, robot: str) -> GenConfig:
    """The :class:`GenConfig` of ``robot`` from notebook 02's params (``unpaired`` only when
    asked for; ``test_plain`` follows from ``clutter``)."""
    splits = {s: int(getattr(P, f"{robot}_n_{s}")) for s in LABELLED}
    if int(getattr(P, f"{robot}_n_unpaired")):
        splits["unpaired"] = int(getattr(P, f"{robot}_n_unpaired"))
    return params.build(GenConfig, P, robot=robot, splits=splits)


def labelled(man: dict) -> dict:
    """The manifest with its labelled splits only (the unpaired split has no markers)."""
    return {**man, "images": {s: r for s, r in man["images"].items() if s != "unpaired"}}


def split_sizes(mans: dict[str, dict]):
    """Images per robot and split (pandas; 0 where a split was not made)."""
    import pandas as pd

    return (
        pd.DataFrame({r: {s: len(m["images"].get(s, [])) for s in SPLITS} for r, m in mans.items()})
        .T.rename_axis("robot")
        .astype(int)
    )


def image_panels(path: str | Path, man: dict, split: str, n: int, folder: str = "clean"):
    """(images, titles) of the first ``n`` images of a split (``unpaired``: its images)."""
    path = Path(path)
    sub = "images" if split == "unpaired" else folder
    recs = man["images"].get(split, [])[:n]
    imgs = [read_rgb(path / split / sub / f"{r['id']:06d}.png") for r in recs]
    return imgs, [f"{path.name} {split} {r['id']}" for r in recs]


def pair_diff_outside_mask(path: str | Path, man: dict, splits=("train", "test_plain"), limit=100):
    """Over the first ``limit`` pairs of each split: (the largest |markers - clean| grey
    difference outside the inpainting mask, the fraction of pairs left out of it because a
    marker that shows on the image was not detected, hence not masked; pairs looked at).

    A marker shows where the marker render's segmentation has it (``seg_markers`` 2 + k)."""
    path = Path(path)
    worst, skipped, n = 0, 0, 0
    for s in splits:
        for r in man["images"].get(s, [])[:limit]:
            name = f"{r['id']:06d}.png"
            seg = read_gray(path / s / "seg_markers" / name, "segmentation")
            shown = {int(v) - 2 for v in np.unique(seg) if v >= 2}
            n += 1
            if any(not r["markers"][k]["detected"] for k in shown):
                skipped += 1
                continue
            a = read_rgb(path / s / "markers" / name).astype(np.int16)
            b = read_rgb(path / s / "clean" / name).astype(np.int16)
            out = read_gray(path / s / "mask" / name, "mask") == 0
            worst = max(worst, int(np.abs(a - b).max(-1)[out].max(initial=0)))
    return worst, (skipped / n if n else 0.0), n


def generation_metrics(timings: dict[str, dict], mans: dict[str, dict]) -> dict[str, float]:
    """Notebook 02's metrics over every generated dataset, and per robot.

    timings : per robot, the ``timing`` dict of a generation run (e.g. :func:`benchmark`).
    """
    import pandas as pd

    out = {}
    tabs = {r: marker_table(labelled(m)) for r, m in mans.items()}
    for key, df in [("", pd.concat(tabs.values()))] + [(f"_{r}", t) for r, t in tabs.items()]:
        if df.empty:
            continue
        det = df[df.detected]
        el = df[df.eligible]
        out[f"label_err_mean_px{key}"] = float(det.err_px.mean())
        out[f"label_err_median_px{key}"] = float(det.err_px.median())
        out[f"label_err_p99_px{key}"] = float(np.percentile(det.err_px, 99))
        out[f"label_err_max_px{key}"] = float(det.err_px.max())
        out[f"label_err_mean_px_1x{key}"] = float(det.err_1x_px.mean())
        out[f"label_err_p99_px_1x{key}"] = float(np.percentile(det.err_1x_px, 99))
        out[f"corner_mean_offset_mean_px{key}"] = float(det.corner_mean_offset_px.mean())
        out[f"corner_mean_offset_max_px{key}"] = float(det.corner_mean_offset_px.max())
        out[f"marker_detect_rate{key}"] = float(el.detected.mean())
        out[f"marker_detect_rate_all{key}"] = float(df.detected.mean())
        out[f"markers_eligible_frac{key}"] = float(df.eligible.mean())
        out[f"label_refined_frac{key}"] = float(det.refined.mean())
    timed = {r: t for r, t in timings.items() if t.get("pairs")}
    for key, ts in [("", list(timed.values()))] + [(f"_{r}", [t]) for r, t in timed.items()]:
        if not ts:
            continue
        pairs = sum(t["pairs"] for t in ts)
        out[f"pairs_per_s{key}"] = pairs / sum(t["wall_s"] for t in ts)
        out[f"render_only_per_s{key}"] = pairs / sum(t["render_s_sum"] / t["workers"] for t in ts)
        # one pair's whole pipeline on one worker (the clutter's cost shows here)
        if all("pipeline_s_sum" in t for t in ts):
            out[f"pair_time_s{key}"] = sum(t["pipeline_s_sum"] for t in ts) / pairs
    for r, m in mans.items():
        for s, recs in m["images"].items():
            out[f"n_pairs_{r}_{s}"] = len(recs)
        out[f"n_unpaired_{r}"] = len(m["images"].get("unpaired", []))
    d = {
        r: m["unpaired_min_config_dist_rad"] for r, m in mans.items() if m["images"].get("unpaired")
    }
    for r, v in d.items():
        out[f"unpaired_min_config_dist_rad_{r}"] = float(v)
    if d:
        out["unpaired_min_config_dist_rad"] = float(min(d.values()))
    clutter = any(m.get("identity", {}).get("config", {}).get("clutter") for m in mans.values())
    out["clutter"] = int(clutter)
    if clutter and "pair_time_s" in out:
        out["pair_time_s_clutter"] = out["pair_time_s"]
    return out


def clutter_timing(P, cam_true: Camera, cam_cal: Camera, specs: dict, n_pairs: int) -> dict:
    """Per robot, seconds per pair of the whole pipeline on one worker (:func:`benchmark` of
    ``n_pairs`` fresh pairs) with clutter off and on, all else as in ``P``, and their ratio."""
    import dataclasses

    out = {}
    for r, spec in specs.items():
        cfg = config_from_params(P, r)
        t = {
            c: ds.benchmark(
                spec, dataclasses.replace(cfg, clutter=c), cam_true, cam_cal, n_pairs, 1
            )
            for c in (False, True)
        }
        off, on = (t[c]["pipeline_s_sum"] / t[c]["pairs"] for c in (False, True))
        out[r] = {"pair_s_plain": off, "pair_s_clutter": on, "ratio": on / off}
    return out
