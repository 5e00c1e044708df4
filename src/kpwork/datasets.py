"""Paired synthetic datasets: generation, label files (seed-000 JSON, COCO keypoints), manifest.

A dataset is one folder per robot, ``<out_root>/<robot>/``::

    manifest.json            params, params hash, cameras, robot, per-image truth, checksums
    timing.json              how long the run that made it took (kept out of the manifest,
                             which is identical for identical params)
    <split>/coco.json        COCO keypoints of the split (one robot instance per image)
    <split>/markers/000000.png   robot with ArUco markers       (RGB)
    <split>/clean/000000.png     same configuration, no markers (RGB)
    <split>/mask/000000.png      inpainting mask (255 inside)
    <split>/labels/000000.json   seed-000 label file
    <split>/depth/000000.png     clean render's camera Z, uint16 in 0.1 mm (0 = background)
    <split>/seg/000000.png       clean render's segmentation: 0 background, 1 robot
    <split>/seg_markers/000000.png  marker render's: 0 background, 1 robot, 2 + k marker k

Images are PNG (lossless: the clean image is the inpainting ground truth; seed 000 used JPEG).
Generation runs in worker processes (one pybullet client each) and writes into a hidden
``.<robot>.partial`` folder, one record per finished image, so an interrupted run resumes; the
folder is renamed into place only when complete.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm.auto import tqdm

from . import geometry as geo
from . import markers as mk
from . import parallel as par
from .camera import Camera
from .fileio import atomic_write_bytes, atomic_write_text, remake_hint
from .params import parse_list
from .robots import PybulletRobot, RobotSpec, marker_points_world

SPLITS = ("train", "val", "test", "eval", "trajectory")
_SPLIT_CODE = {s: i for i, s in enumerate(SPLITS)}
FORMAT_VERSION = 1


class DatasetError(ValueError):
    """A dataset request that cannot be honoured (params mismatch, bad split, missing files)."""


@dataclass(frozen=True)
class GenConfig:
    """Everything that defines a dataset's content (its hash names the dataset's params).

    splits : images per split; ``eval`` configurations are spread over the workspace by
        farthest-point sampling, ``trajectory`` is one continuous motion, the others random.
    label_supersample : each marker found on the 1x image is re-detected on a window of the
        same scene rendered at this odd factor (anti-aliased, as a real camera integrates
        light over a pixel); 1 keeps the 1x corners.
    """

    robot: str
    splits: dict
    seed: int = 0
    label_supersample: int = 3
    mask_scale: float = 1.5
    bb_size_px: float = 40.0
    image_noise_std: float = 0.0
    randomize_light: bool = True
    randomize_background: bool = False
    background_rgb: tuple = (96, 104, 112)
    min_side_px: float = 15.0
    max_normal_deg: float = 60.0
    min_visible_frac: float = 0.999
    margin_px: float = 12.0
    trajectory_waypoints: int = 6

    def __post_init__(self) -> None:
        bad = [s for s in self.splits if s not in SPLITS]
        if bad:
            raise DatasetError(f"unknown split {bad[0]!r}; splits are {SPLITS}")
        for s, n in self.splits.items():
            if not isinstance(n, int) or n < 0:
                raise DatasetError(f"split {s!r}: image count must be an integer >= 0, got {n!r}")
        if self.label_supersample < 1 or self.label_supersample % 2 == 0:
            raise DatasetError(f"label_supersample must be odd and >= 1, got "
                               f"{self.label_supersample}")


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _file_sha(path: Path) -> str:
    return _sha256(Path(path).read_bytes())


def dataset_identity(spec: RobotSpec, cfg: GenConfig, cam_true: Camera, cam_cal: Camera) -> dict:
    """The dict whose hash identifies a dataset: config, robot files, markers, cameras
    (in its JSON form, so that it compares equal to a manifest's copy)."""
    return json.loads(json.dumps({
        "format": FORMAT_VERSION,
        "config": asdict(cfg),
        "robot": {"name": spec.name, "urdf_sha256": _file_sha(spec.urdf),
                  "render_overhead_px": spec.render_overhead_px,
                  "active_joints": list(spec.active_joints), "held": spec.held,
                  "sample_range": spec.sample_range.tolist(),
                  "T_world_base": np.round(spec.T_world_base, 12).tolist(),
                  "markers": [{"name": m.name, "link": m.link, "id": m.aruco_id,
                               "side_m": m.side_m, "border_cells": m.border_cells,
                               "T_link_marker": np.round(m.T_link_marker, 12).tolist()}
                              for m in spec.markers]},
        "camera_true": cam_true.to_dict(),
        "camera": cam_cal.to_dict(),
    }))


def identity_hash(identity: dict) -> str:
    return _sha256(json.dumps(identity, sort_keys=True).encode())[:16]


# ---------------------------------------------------------------------- configurations
class ConfigChecker:
    """Accepts a configuration when every keypoint and link origin projects inside the image
    (with a margin), no link is below the base plane, and no two non-adjacent links touch."""

    def __init__(self, spec: RobotSpec, cam: Camera, margin_px: float) -> None:
        import pybullet as pb

        self.pb, self.spec, self.cam, self.margin = pb, spec, cam, margin_px
        self.client = pb.connect(pb.DIRECT)
        self.robot = PybulletRobot(spec, self.client)
        n = pb.getNumJoints(self.robot.body, physicsClientId=self.client)
        parent = {j: pb.getJointInfo(self.robot.body, j, physicsClientId=self.client)[16]
                  for j in range(n)}
        links = list(range(-1, n))
        self.pairs = [(a, b) for i, a in enumerate(links) for b in links[i + 1:]
                      if parent.get(b) != a and parent.get(a) != b
                      and parent.get(parent.get(b, -9), -9) != a]  # skip neighbours and next
        self.links = [k for k in self.robot.link_index if self.robot.link_index[k] >= 0]

    def close(self) -> None:
        self.pb.disconnect(self.client)

    def ok(self, q: np.ndarray) -> bool:
        self.robot.set_q(q)
        T_wm = self.robot.T_world_markers()
        P = np.concatenate([T_wm[:, :3, 3]] + [self.robot.T_world_link(k)[None, :3, 3]
                                               for k in self.links])
        P_base = geo.transform_points(geo.inverse(self.spec.T_world_base), P)
        if np.any(P_base[:, 2] < 0.02):
            return False
        P_cam = geo.transform_points(self.cam.T_cam_world, P)
        if np.any(P_cam[:, 2] < 0.05):
            return False
        uv = self.cam.project(P)
        m = self.margin
        W, H = self.cam.width, self.cam.height
        if np.any(uv < m) or np.any(uv[:, 0] > W - 1 - m) or np.any(uv[:, 1] > H - 1 - m):
            return False
        body, c = self.robot.body, self.client
        for a, b in self.pairs:
            if self.pb.getClosestPoints(body, body, 0.0, a, b, physicsClientId=c):
                return False
        return True

    def keypoints_px(self, q: np.ndarray) -> np.ndarray:
        self.robot.set_q(q)
        return self.cam.project(self.robot.T_world_markers()[:, :3, 3])


def sample_configurations(spec: RobotSpec, cam: Camera, cfg: GenConfig) -> dict[str, np.ndarray]:
    """(n, dof) configurations per split, deterministic in ``cfg.seed``."""
    out = {}
    checker = ConfigChecker(spec, cam, cfg.margin_px)
    try:
        for split, n in cfg.splits.items():
            rng = np.random.default_rng([cfg.seed, _SPLIT_CODE[split], 7])
            if split == "eval":
                out[split] = _spread(checker, spec, rng, n)
            elif split == "trajectory":
                out[split] = _trajectory(checker, spec, rng, n, cfg.trajectory_waypoints)
            else:
                out[split] = _random_valid(checker, spec, rng, n)
    finally:
        checker.close()
    return out


def _random_valid(checker: ConfigChecker, spec: RobotSpec, rng, n: int,
                  max_tries: int = 200) -> np.ndarray:
    qs = []
    tries = 0
    while len(qs) < n:
        q = spec.sample_q(rng, 1)[0]
        tries += 1
        if checker.ok(q):
            qs.append(q)
        elif tries > max_tries * max(n, 1):
            raise DatasetError(f"{spec.name}: only {len(qs)} of {n} configurations found valid "
                               f"in {tries} draws; widen sample_range or the camera view")
    return np.array(qs).reshape(n, spec.dof)


def _spread(checker, spec, rng, n: int, pool: int = 1500) -> np.ndarray:
    """n valid configurations whose keypoints cover the image: farthest-point sampling over the
    stacked keypoint positions of a pool of valid random configurations."""
    if n == 0:
        return np.zeros((0, spec.dof))
    cand = _random_valid(checker, spec, rng, max(pool, n))
    feats = np.stack([checker.keypoints_px(q).ravel() for q in cand])
    chosen = [int(np.argmin(np.linalg.norm(feats - feats.mean(0), axis=1)))]
    d = np.linalg.norm(feats - feats[chosen[0]], axis=1)
    while len(chosen) < n:
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(feats - feats[i], axis=1))
    return cand[chosen]


def _trajectory(checker, spec, rng, n: int, n_way: int) -> np.ndarray:
    """A continuous motion through random valid waypoints (cosine-eased straight segments in
    joint space), every frame checked; an invalid segment is redrawn."""
    if n == 0:
        return np.zeros((0, spec.dof))
    n_way = max(2, n_way)
    per = max(1, int(np.ceil((n - 1) / (n_way - 1))))
    way = [_random_valid(checker, spec, rng, 1)[0]]
    frames = [way[0]]
    while len(frames) < n:
        for _ in range(200):
            nxt = _random_valid(checker, spec, rng, 1)[0]
            s = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, per + 1) / per)
            seg = way[-1] + s[:, None] * (nxt - way[-1])
            if all(checker.ok(q) for q in seg):
                break
        else:
            raise DatasetError(f"{spec.name}: no valid trajectory segment found")
        way.append(nxt)
        frames.extend(seg)
    return np.array(frames[:n])


# ---------------------------------------------------------------------- one image
def random_light(rng: np.random.Generator):
    from .render import Light

    az = rng.uniform(-np.pi / 2, np.pi / 2)  # from the camera side (-y), left to right
    el = rng.uniform(0.2, 1.3)
    d = (np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el))
    tint = rng.uniform(0.9, 1.0, 3)
    return Light(direction=tuple(float(x) for x in d), color=tuple(float(x) for x in tint),
                 ambient=float(rng.uniform(0.45, 0.7)), diffuse=float(rng.uniform(0.25, 0.5)),
                 specular=float(rng.uniform(0.0, 0.1)))


def _png(img: np.ndarray) -> bytes:
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    # the "up" filter alone: libpng's default tries all five filters on every row, which took
    # 2.5x as long for files of the same size (lossless either way)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1,
                                         cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP])
    if not ok:
        raise DatasetError("PNG encoding failed")
    return buf.tobytes()


_SEALED: set[str] = set()


@contextlib.contextmanager
def sealed(*splits: str):
    """Inside the block, reading an image of any of ``splits`` raises DatasetError: the code
    that makes a choice by looking at results (checkpoints, defaults, settings) runs inside
    ``sealed("test")``, so the test split is read only by the final evaluation."""
    added = set(splits) - _SEALED
    seal(*splits)
    try:
        yield
    finally:
        unseal(*added)


def seal(*splits: str) -> None:
    """:func:`sealed` for a notebook, whose choices span several cells: ``seal("test")``
    before them, :func:`unseal` before the final evaluation."""
    unknown = set(splits) - set(SPLITS)
    if unknown:
        raise DatasetError(f"seal: unknown splits {sorted(unknown)}; splits are {SPLITS}")
    _SEALED.update(splits)


def unseal(*splits: str) -> None:
    _SEALED.difference_update(splits)


def check_unsealed(path: str | Path) -> None:
    """DatasetError when ``path`` lies in a folder named after a split sealed by
    :func:`sealed` (a dataset's ``<split>/`` folders, an inpainted dataset's too)."""
    hit = _SEALED.intersection(Path(path).parts)
    if hit:
        raise DatasetError(f"{path}: the {sorted(hit)[0]} split is sealed here (a choice is "
                           "being made; only the final evaluation reads it)")


def read_gray(path: str | Path, what: str = "image") -> np.ndarray:
    """(H, W) uint8 from an image file (a mask, a segmentation); a clear error naming
    ``what`` if it cannot be read."""
    check_unsealed(path)
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise DatasetError(f"cannot read {what} {path}")
    return img


def read_rgb(path: str | Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an image file; a clear error if it cannot be read."""
    check_unsealed(path)
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(f"cannot read image {path}")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def _add_noise(rgb: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
    if noise is None:
        return rgb
    return np.clip(rgb.astype(np.float32) + noise, 0, 255).round().astype(np.uint8)


def _window(corners: np.ndarray, W: int, H: int, pad: float) -> tuple[int, int, int, int]:
    lo = np.floor(corners.min(0) - pad).astype(int)
    hi = np.ceil(corners.max(0) + pad).astype(int)
    x0, y0 = max(lo[0], 0), max(lo[1], 0)
    x1, y1 = min(hi[0], W - 1), min(hi[1], H - 1)
    return int(x0), int(y0), int(x1 - x0 + 1), int(y1 - y0 + 1)


def _side(c: np.ndarray) -> float:
    return float(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1).mean())


def merge_windows(boxes: dict, overhead_px: float = 20000.0) -> list[tuple[tuple, list]]:
    """Group windows ``{key: (x0, y0, w, h)}`` so that fewer, larger renders cost less.

    Each render costs about ``overhead_px`` pixels' worth of time before it rasterises a pixel
    (pybullet transforms every triangle of the scene per call); two windows are merged while
    their bounding box costs less than the two apart. Returns ``[(window, [keys])]``.
    """
    groups = [(tuple(b), [k]) for k, b in boxes.items()]

    def union(a, b):
        x0, y0 = min(a[0], b[0]), min(a[1], b[1])
        x1, y1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
        return (x0, y0, x1 - x0, y1 - y0)

    merged = True
    while merged and len(groups) > 1:
        merged = False
        best = None
        for i in range(len(groups)):
            for j in range(i + 1, len(groups)):
                a, b = groups[i][0], groups[j][0]
                u = union(a, b)
                gain = a[2] * a[3] + b[2] * b[3] + overhead_px - u[2] * u[3]
                if gain > 0 and (best is None or gain > best[0]):
                    best = (gain, i, j, u)
        if best is not None:
            _, i, j, u = best
            groups[i] = (u, groups[i][1] + groups[j][1])
            del groups[j]
            merged = True
    return groups


class _Worker:
    """Renders and labels images; one per process (it owns a pybullet client)."""

    def __init__(self, spec, cfg: GenConfig, cam_true: dict, cam_cal: dict, root: str) -> None:
        from .render import PairRenderer

        cv2.setNumThreads(1)
        self.spec, self.cfg, self.root = spec, cfg, Path(root)
        self.cam = Camera.from_dict(cam_true)
        self.cal = Camera.from_dict(cam_cal)
        self.pr = PairRenderer(spec, background_rgb=cfg.background_rgb)
        self.labels = {b: 2 + k for k, b in enumerate(self.pr.marker_bodies)}
        self.labels[self.pr.robot.body] = 1
        self.T_base_world = geo.inverse(spec.T_world_base)

    def _seg(self, seg: np.ndarray) -> np.ndarray:
        out = np.zeros(seg.shape, np.uint8)
        for body, lab in self.labels.items():
            out[seg == body] = lab
        return out

    def run(self, split: str, idx: int, q: np.ndarray) -> dict:
        cfg, cam, spec = self.cfg, self.cam, self.spec
        t0 = time.perf_counter()
        rng = np.random.default_rng([cfg.seed, _SPLIT_CODE[split], int(idx)])
        from .render import Light

        light = random_light(rng) if cfg.randomize_light else Light()
        bg = tuple(int(c) for c in rng.integers(30, 226, 3)) if cfg.randomize_background \
            else tuple(cfg.background_rgb)
        noise = (cfg.image_noise_std * rng.standard_normal((cam.height, cam.width, 3),
                                                           dtype=np.float32)
                 if cfg.image_noise_std > 0 else None)

        # the clean image first; the marker image is the clean one with the markers' windows
        # rendered over it (render_over: the same frame as a full render, fewer triangles).
        # With s > 1 those windows are rendered at s x and as large as the label windows
        # below (+ 1 px): the marker image comes from their 1x samples, the label windows are
        # cut from them. spec.render_overhead_px is a window render's fixed cost in pixels of
        # a 1x render; at s x, each window pixel costs s**2 of them (merging)
        s = cfg.label_supersample
        T_wm = self.pr.pose(q, markers=False)
        t_r = time.perf_counter()
        clean = self.pr.render(cam, light, 1, bg)
        self.pr.show_markers(T_wm)
        boxes = self.pr.marker_windows(cam, 5, 0.5) if s > 1 else self.pr.marker_windows(cam)
        wins = merge_windows(boxes, spec.render_overhead_px / s**2)
        marked, canvases = self.pr.render_over(cam, clean, [w for w, _ in wins], light, s)
        t_render = time.perf_counter() - t_r
        img_m = _add_noise(marked.rgb, noise)
        det = mk.detect(img_m, spec.aruco_dict)
        known = {m.aruco_id for m in spec.markers}
        det = {i: c for i, c in det.items() if i in known}
        refined = {}
        if s > 1 and det:
            for pad_scale in (0.5, 1.0):  # a marker the first window misses gets a wider one
                todo = {i: c for i, c in det.items() if i not in refined}
                boxes = {i: _window(c, cam.width, cam.height, pad_scale * _side(c) + 4)
                         for i, c in todo.items()}
                for win, ids in merge_windows(boxes, spec.render_overhead_px / s**2):
                    x0, y0, w, h = win
                    t_r = time.perf_counter()
                    crop = next((c for c in (cv.rgb(win) for cv in canvases) if c is not None),
                                None)
                    if crop is None:
                        crop = self.pr.render_window(cam, win, s, light)
                    t_render += time.perf_counter() - t_r
                    crop = _add_noise(crop, None if noise is None else noise[y0:y0 + h, x0:x0 + w])
                    d2 = mk.detect(crop, spec.aruco_dict)
                    refined.update({i: d2[i] + [x0, y0] for i in ids if i in d2})
        corners_det = {i: refined.get(i, c) for i, c in det.items()}
        img_c = _add_noise(clean.rgb, noise)

        # truth
        centres_w, corners_w = marker_points_world(T_wm, spec.markers)
        uv_true = cam.project(centres_w)
        cuv_true = cam.project(corners_w.reshape(-1, 3)).reshape(-1, 4, 2)
        P_cam = geo.transform_points(cam.T_cam_world, centres_w)
        seg_m = self._seg(marked.seg)
        rec_markers = []
        kp, boxes = [], []
        for k, m in enumerate(spec.markers):
            n_cam = cam.T_cam_world[:3, :3] @ (-T_wm[k][:3, 2])  # outward normal, camera frame
            normal_deg = float(np.degrees(np.arccos(np.clip(-n_cam[2], -1, 1))))
            side_px = float(np.linalg.norm(cuv_true[k] - np.roll(cuv_true[k], 1, 0), axis=1).mean())
            poly = np.zeros(seg_m.shape, np.uint8)
            cv2.fillPoly(poly, [np.round(cuv_true[k] * 16).astype(np.int32)], 1, shift=4)
            n_in = int(poly.sum())
            inside = bool(np.all(cuv_true[k] >= 0) and np.all(cuv_true[k, :, 0] <= cam.width - 1)
                          and np.all(cuv_true[k, :, 1] <= cam.height - 1))
            vis = float((seg_m[poly > 0] == 2 + k).mean()) if n_in else 0.0
            eligible = bool(side_px >= cfg.min_side_px and normal_deg <= cfg.max_normal_deg
                            and vis >= cfg.min_visible_frac and inside and P_cam[k, 2] > 0)
            r = {"name": m.name, "id": m.aruco_id, "uv_true": uv_true[k].tolist(),
                 "corners_true_px": cuv_true[k].tolist(), "side_px": side_px,
                 "normal_deg": normal_deg, "visible_frac": vis, "eligible": eligible,
                 "P_base": geo.transform_points(self.T_base_world, centres_w[k:k + 1])[0].tolist()}
            if m.aruco_id in corners_det:
                c = corners_det[m.aruco_id]
                uv = mk.centre(c, self.cal)
                uv_1x = mk.centre(det[m.aruco_id], self.cal)
                r.update(detected=True, refined=m.aruco_id in refined, uv=uv.tolist(),
                         corners_px=c.tolist(),
                         err_1x_px=float(np.linalg.norm(uv_1x - uv_true[k])),
                         corner_mean_offset_px=float(np.linalg.norm(c.mean(0) - uv)),
                         err_px=float(np.linalg.norm(uv - uv_true[k])))
                kp.append([[float(uv[0]), float(uv[1]), 1]])
                b = cfg.bb_size_px / 2
                boxes.append([float(uv[0] - b), float(uv[1] - b),
                              float(uv[0] + b), float(uv[1] + b)])
            else:
                r.update(detected=False, refined=False, uv=None, corners_px=None, err_1x_px=None,
                         corner_mean_offset_px=None, err_px=None)
                kp.append([[0.0, 0.0, 0]])  # not found: no fabricated position
                boxes.append([0.0, 0.0, 0.0, 0.0])
            rec_markers.append(r)
        msk = mk.mask((cam.height, cam.width), list(corners_det.values()), cfg.mask_scale)

        name = f"{idx:06d}"
        _check_labels(split, idx, rec_markers, kp, boxes)
        label = {"id": int(idx), "image_rgb": f"{name}.png", "bboxes": boxes, "keypoints": kp}
        depth_mm10 = np.where(clean.seg >= 0, np.clip(clean.depth * 1e4, 0, 65535), 0) \
            .round().astype(np.uint16)
        files = {
            f"{split}/markers/{name}.png": _png(img_m),
            f"{split}/clean/{name}.png": _png(img_c),
            f"{split}/mask/{name}.png": _png(msk),
            f"{split}/depth/{name}.png": _png(depth_mm10),
            f"{split}/seg/{name}.png": _png(self._seg(clean.seg)),
            f"{split}/seg_markers/{name}.png": _png(seg_m),
            f"{split}/labels/{name}.json": json.dumps(label, indent=1).encode(),
        }
        sums = {}
        for rel, data in files.items():
            atomic_write_bytes(self.root / rel, data)
            sums[rel] = _sha256(data)
        robot_px = np.argwhere(clean.seg == self.pr.robot.body)
        if len(robot_px):
            (y0, x0), (y1, x1) = robot_px.min(0), robot_px.max(0)
            bbox = [float(x0), float(y0), float(x1 - x0 + 1), float(y1 - y0 + 1)]
        else:
            bbox = [0.0, 0.0, 0.0, 0.0]
        rec = {"id": int(idx), "split": split, "q": [float(v) for v in q],
               "markers": rec_markers, "robot_bbox_xywh": bbox, "robot_area_px": int(len(robot_px)),
               "light": asdict(light), "background_rgb": list(bg), "files": sums,
               "t_render_s": t_render, "t_total_s": time.perf_counter() - t0}
        atomic_write_text(self.root / "records" / split / f"{name}.json", json.dumps(rec))
        return rec


def _check_labels(split: str, idx: int, rec_markers: list[dict], kp: list, boxes: list) -> None:
    """DatasetError before a pair's files are written when a detected marker's label is not a
    finite pixel (a camera that does not project: a later stage would train on NaN)."""
    for r, k, b in zip(rec_markers, kp, boxes, strict=True):
        vals = [*k[0], *b] + ([v for c in r["corners_px"] for v in c] if r["detected"] else [])
        if not np.all(np.isfinite(vals)):
            raise DatasetError(f"{split} pair {idx}: marker {r['name']!r} has a non-finite "
                               f"label {k[0]} (corners {r['corners_px']}); the cameras do not "
                               "project, nothing of this pair is written")


def _run_pair(worker: _Worker, item: tuple) -> dict:
    split, idx, q = item
    return worker.run(split, idx, np.asarray(q))


def _close_worker(worker: _Worker) -> None:
    worker.pr.close()


# ---------------------------------------------------------------------- the dataset
@dataclass
class Generated:
    """What :func:`generate` made or found: path, whether it was reused, timing."""

    path: Path
    reused: bool
    n_pairs: int
    timing: dict = field(default_factory=dict)


def generate(spec: RobotSpec, cfg: GenConfig, cam_true: Camera, cam_cal: Camera,
             out_dir: str | Path, workers: int = 2, overwrite: bool = False,
             progress: bool = True, chunk: int = 8,
             scheduler: str | None = None) -> Generated:
    """Generate (or reuse, or resume) the dataset ``out_dir`` for ``spec`` and ``cfg``.

    cam_true renders and gives the truth; cam_cal (the stage-01 calibration) is recorded for
    later stages and undistorts detected corners for the centre labels.
    An existing ``out_dir`` made with other params is an error unless ``overwrite``.
    The pairs render on ``workers`` local processes, or on the Dask cluster at ``scheduler``
    (None: ``$KPWORK_DASK_SCHEDULER``; ``""``: local), :mod:`kpwork.parallel`; the files are
    the same either way.
    """
    out_dir = Path(out_dir)
    ident = dataset_identity(spec, cfg, cam_true, cam_cal)
    h = identity_hash(ident)
    if out_dir.exists():
        man = out_dir / "manifest.json"
        try:
            old = json.loads(man.read_text()) if man.exists() else None
        except (UnicodeDecodeError, json.JSONDecodeError):
            old = None  # a truncated manifest: the folder is not a finished dataset
        if old is not None and old.get("params_hash") == h:
            tfile = out_dir / "timing.json"
            timing = json.loads(tfile.read_text()) if tfile.exists() else {}
            return Generated(out_dir, True, sum(len(v) for v in old["images"].values()), timing)
        if not overwrite:
            raise DatasetError(
                f"dataset folder {out_dir} exists with other params "
                f"({_diff(old.get('identity', {}) if old else {}, ident)}); set overwrite to "
                f"replace it, or choose another out_root")
    partial = out_dir.parent / f".{out_dir.name}.partial"
    ident_path = partial / "identity.json"
    if partial.exists() and (not ident_path.exists()
                             or json.loads(ident_path.read_text()).get("hash") != h):
        shutil.rmtree(partial)
    partial.mkdir(parents=True, exist_ok=True)
    atomic_write_text(ident_path, json.dumps({"hash": h, "identity": ident}))

    qs = sample_configurations(spec, cam_true, cfg)
    todo = [(s, i, q.tolist()) for s, Q in qs.items() for i, q in enumerate(Q)
            if not (partial / "records" / s / f"{i:06d}.json").exists()]
    # absolute: a Dask worker's current folder is not ours (data/ must be on a shared disk)
    args = (spec, cfg, cam_true.to_dict(), cam_cal.to_dict(), str(partial.absolute()))
    t0 = time.perf_counter()
    recs = []
    bar = tqdm(total=len(todo), desc=f"{spec.name} pairs", disable=not progress)
    # one chunk or less is rendered here: a pool would only add its start-up
    for rec in par.imap_ordered(_run_pair, todo, workers=1 if len(todo) <= chunk else workers,
                                init=_Worker, initargs=args, teardown=_close_worker,
                                chunksize=chunk, scheduler=scheduler):
        recs.append(rec)
        bar.update()
    bar.close()
    wall = time.perf_counter() - t0
    timing = {"wall_s": wall, "pairs": len(todo), "workers": max(1, workers),
              "render_s_sum": float(sum(r.get("t_render_s", 0.0) for r in recs)),
              "pipeline_s_sum": float(sum(r.get("t_total_s", 0.0) for r in recs))}
    _finalize(partial, out_dir, spec, cfg, ident, h, qs, timing)
    return Generated(out_dir, False, sum(len(q) for q in qs.values()), timing)


def _diff(old: dict, new: dict, prefix: str = "") -> str:
    """First differing key between two identity dicts, for the error message."""
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if a != b:
            if isinstance(a, dict) and isinstance(b, dict):
                return _diff(a, b, f"{prefix}{k}.")
            return f"{prefix}{k}: {a!r} there, {b!r} asked"
    return "no manifest"


def _finalize(partial: Path, out_dir: Path, spec, cfg, ident, h, qs, timing) -> None:
    images = {}
    for s, Q in qs.items():
        recs = [json.loads((partial / "records" / s / f"{i:06d}.json").read_text())
                for i in range(len(Q))]
        for r in recs:  # timings vary run to run; they go to timing.json, not the manifest
            r.pop("t_render_s", None)
            r.pop("t_total_s", None)
        images[s] = recs
        coco = coco_dict(spec, recs, ident["camera_true"]["width"], ident["camera_true"]["height"])
        data = json.dumps(coco).encode()
        atomic_write_bytes(partial / s / "coco.json", data)
        for r in recs:
            r["files"][f"{s}/coco.json"] = _sha256(data)
    T_cam_base = np.asarray(ident["camera"]["T_cam_world"]) @ spec.T_world_base
    T_cam_base_true = np.asarray(ident["camera_true"]["T_cam_world"]) @ spec.T_world_base
    manifest = {"format": FORMAT_VERSION, "params_hash": h, "identity": ident,
                "keypoint_names": spec.keypoint_names, "T_cam_base": T_cam_base.tolist(),
                "T_cam_base_true": T_cam_base_true.tolist(), "images": images}
    atomic_write_text(partial / "manifest.json", json.dumps(manifest))
    atomic_write_text(partial / "timing.json", json.dumps(timing))
    shutil.rmtree(partial / "records")
    (partial / "identity.json").unlink()
    if out_dir.exists():
        trash = out_dir.parent / f".{out_dir.name}.old"
        shutil.rmtree(trash, ignore_errors=True)
        out_dir.rename(trash)
        partial.rename(out_dir)
        shutil.rmtree(trash)
    else:
        partial.rename(out_dir)


def coco_dict(spec: RobotSpec, recs: list[dict], width: int, height: int) -> dict:
    """COCO keypoints for one split: one robot instance per image, v = 2 when the marker was
    detected, (0, 0, 0) when not. ``area`` is the robot's pixel count (OKS scale)."""
    K = len(spec.markers)
    cat = {"id": 1, "name": spec.name, "supercategory": "robot",
           "keypoints": spec.keypoint_names,
           "skeleton": [[k + 1, k + 2] for k in range(K - 1)]}
    images, anns = [], []
    for r in recs:
        images.append({"id": r["id"], "file_name": f"{r['id']:06d}.png", "width": width,
                       "height": height})
        kps = []
        for m in r["markers"]:
            kps += [m["uv"][0], m["uv"][1], 2] if m["detected"] else [0, 0, 0]
        anns.append({"id": r["id"] + 1, "image_id": r["id"], "category_id": 1, "iscrowd": 0,
                     "keypoints": kps,
                     "num_keypoints": int(sum(m["detected"] for m in r["markers"])),
                     "bbox": r["robot_bbox_xywh"], "area": float(r["robot_area_px"])})
    return {"info": {"description": f"kpwork synthetic {spec.name}"}, "images": images,
            "annotations": anns, "categories": [cat]}


# ---------------------------------------------------------------------- reading
def config_from_params(P, robot: str) -> GenConfig:
    """The :class:`GenConfig` of ``robot`` from notebook 02's params."""
    return GenConfig(
        robot=robot,
        splits={s: int(getattr(P, f"{robot}_n_{s}")) for s in SPLITS},
        seed=P.seed, label_supersample=P.label_supersample, mask_scale=P.mask_scale,
        bb_size_px=P.bb_size_px, image_noise_std=P.image_noise_std,
        randomize_light=P.randomize_light, randomize_background=P.randomize_background,
        background_rgb=tuple(int(v) for v in parse_list(P.background_rgb, int)),
        min_side_px=P.min_side_px, max_normal_deg=P.max_normal_deg,
        trajectory_waypoints=P.trajectory_waypoints)


def benchmark(spec: RobotSpec, cfg: GenConfig, cam_true: Camera, cam_cal: Camera,
              n_pairs: int, workers: int) -> dict:
    """Timing of a fresh ``n_pairs`` dataset like ``cfg``'s, generated into a temporary folder
    and deleted: the speed figures never depend on whether the real datasets were reused."""
    import dataclasses
    import tempfile

    bcfg = dataclasses.replace(cfg, splits={"train": int(n_pairs)}, seed=cfg.seed + 1000)
    with tempfile.TemporaryDirectory(prefix="kpwork-bench-") as tmp:
        # on this machine even when a Dask cluster renders the datasets: the figure is this
        # machine's speed, and a cluster's workers would not see this temporary folder
        g = generate(spec, bcfg, cam_true, cam_cal, Path(tmp) / spec.name, workers=workers,
                     progress=False, scheduler="")
    return g.timing


def generation_metrics(timings: dict[str, dict], mans: dict[str, dict]) -> dict[str, float]:
    """Notebook 02's metrics over every generated dataset, and per robot.

    timings : per robot, the ``timing`` dict of a generation run (e.g. :func:`benchmark`).
    """
    import pandas as pd

    out = {}
    tabs = {r: marker_table(m) for r, m in mans.items()}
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
    for r, m in mans.items():
        for s, recs in m["images"].items():
            out[f"n_pairs_{r}_{s}"] = len(recs)
    return out


INPAINTED_METHODS = ("telea", "ns", "learned")  # the folder names of stage 03's datasets


def _made_by(path: Path, man: dict | None = None) -> str:
    """The stage that writes the dataset folder ``path``: 03 for an inpainted copy (its
    manifest names a method; a folder named after one), else 02."""
    if man is not None:
        return "03_inpainting" if "method" in man.get("identity", {}) else "02_synthetic_pairs"
    return "03_inpainting" if Path(path).name in INPAINTED_METHODS else "02_synthetic_pairs"


def _hint(path: Path, man: dict | None = None) -> str:
    return remake_hint(_made_by(path, man), os.environ.get("KPWORK_PROFILE"))


def load_manifest(path: str | Path, verify: bool = True) -> dict:
    """The manifest of a dataset folder, its files checked against it (:func:`check_intact`).

    DatasetError names the folder, the stage that makes it and its make target when there is
    no manifest, it is not valid JSON (a truncated write) or a file differs from it.
    """
    path = Path(path)
    p = path / "manifest.json"
    if not p.exists():
        raise DatasetError(f"{path} is not a finished dataset (no manifest.json); "
                           f"{_hint(path)} makes it")
    try:
        man = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(f"cannot read the manifest {p} ({type(e).__name__}: {e}); "
                           f"{_hint(path)} remakes it") from e
    if not isinstance(man, dict) or not ("images" in man or "files" in man):
        raise DatasetError(f"{p} is not a dataset manifest; {_hint(path)} remakes it")
    if verify:
        check_intact(path, man)
    return man


def manifest_files(man: dict) -> dict[str, str]:
    """{relative path: SHA-256} of every file a manifest lists (a paired dataset's per-image
    ``files``, an inpainted one's top-level ``files``)."""
    if "files" in man:
        return dict(man["files"])
    out = {}
    for recs in man["images"].values():
        for r in recs:
            out.update(r["files"])
    return out


def stamp_path(path: str | Path) -> Path:
    """Where :func:`check_intact` keeps the stamp of a dataset folder: beside it (hidden), so
    the folder's own files stay what its stage wrote."""
    path = Path(path)
    return path.parent / f".{path.name}.verified.json"


def _stat_key(st: os.stat_result) -> list[int]:
    # a replaced file has a new inode, an edited one a new mtime (and mostly size)
    return [st.st_size, st.st_mtime_ns, st.st_ino]


def check_intact(path: str | Path, man: dict | None = None) -> None:
    """DatasetError naming the files of ``path`` that are missing or differ from its manifest,
    the stage that made them and the command that remakes them.

    Cheap on a second look: a file whose size, mtime and inode match the stamp of the last
    check that hashed it (:func:`stamp_path`, valid for the same manifest file) is taken as
    verified; any other file is hashed. The stamp is rewritten after a clean check.
    """
    path = Path(path)
    if man is None:
        man = load_manifest(path, verify=False)
    files = manifest_files(man)
    man_key = _stat_key((path / "manifest.json").stat())
    sp = stamp_path(path)
    try:
        stamp = json.loads(sp.read_text())
        known = stamp["files"] if stamp.get("manifest") == man_key else {}
    except (OSError, ValueError, KeyError, TypeError):
        known = {}
    seen, missing, differ = {}, [], []
    for rel, sha in files.items():
        f = path / rel
        try:
            key = _stat_key(f.stat())
        except FileNotFoundError:
            missing.append(rel)
            continue
        if known.get(rel) != key and _file_sha(f) != sha:
            differ.append(rel)
            continue
        seen[rel] = key
    if missing or differ:
        parts = [f"{len(x)} {what} ({', '.join(sorted(x)[:5])}{', ...' if len(x) > 5 else ''})"
                 for x, what in ((missing, "missing"), (differ, "changed since it was made"))
                 if x]
        raise DatasetError(f"dataset {path}: {' and '.join(parts)} of {len(files)} files its "
                           f"manifest lists; {_hint(path, man)} made it and remakes it")
    if seen != known:
        with contextlib.suppress(OSError):  # a read-only copy is checked in full each time
            atomic_write_text(sp, json.dumps({"manifest": man_key, "files": seen}))


def verify(path: str | Path) -> list[str]:
    """Files whose checksum differs from the manifest (empty when the dataset is intact);
    every file is hashed."""
    path = Path(path)
    man = load_manifest(path, verify=False)
    bad = []
    for rel, sha in manifest_files(man).items():
        f = path / rel
        if not f.exists() or _file_sha(f) != sha:
            bad.append(rel)
    return sorted(set(bad))


def marker_tables(mans: dict[str, dict]):
    """:func:`marker_table` of several datasets, with a ``robot`` column."""
    import pandas as pd

    return pd.concat([marker_table(m).assign(robot=r) for r, m in mans.items()],
                     ignore_index=True)


def marker_table(man: dict, splits=None):
    """One row per (image, marker) with truth, detection and label error (pandas DataFrame)."""
    import pandas as pd

    rows = []
    for s, recs in man["images"].items():
        if splits is not None and s not in splits:
            continue
        for r in recs:
            for m in r["markers"]:
                rows.append({"split": s, "image": r["id"], "marker": m["name"],
                             "detected": m["detected"], "eligible": m["eligible"],
                             "refined": m["refined"], "err_px": m["err_px"],
                             "err_1x_px": m["err_1x_px"],
                             "corner_mean_offset_px": m["corner_mean_offset_px"],
                             "side_px": m["side_px"], "normal_deg": m["normal_deg"],
                             "visible_frac": m["visible_frac"],
                             "u_true": m["uv_true"][0], "v_true": m["uv_true"][1]})
    return pd.DataFrame(rows)
