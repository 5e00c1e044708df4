"""One pair of the dataset: the marker and clean renders of a configuration, the markers
detected in it, labels, masks and boxes, written by a worker process."""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np

from .. import geometry as geo
from .. import markers as mk
from ..camera import Camera
from ..fileio import atomic_write_bytes, atomic_write_text
from ..robots import marker_points_world
from .config import _SPLIT_CODE, DatasetError, GenConfig, _sha256


# ---------------------------------------------------------------------- one image
def random_light(rng: np.random.Generator):
    from ..render import Light

    az = rng.uniform(-np.pi / 2, np.pi / 2)  # from the camera side (-y), left to right
    el = rng.uniform(0.2, 1.3)
    d = (np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el))
    tint = rng.uniform(0.9, 1.0, 3)
    return Light(
        direction=tuple(float(x) for x in d),
        color=tuple(float(x) for x in tint),
        ambient=float(rng.uniform(0.45, 0.7)),
        diffuse=float(rng.uniform(0.25, 0.5)),
        specular=float(rng.uniform(0.0, 0.1)),
    )


def _png(img: np.ndarray) -> bytes:
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    # the "up" filter alone: libpng's default tries all five filters on every row, which took
    # 2.5x as long for files of the same size (lossless either way)
    ok, buf = cv2.imencode(
        ".png",
        img,
        [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP],
    )
    if not ok:
        raise DatasetError("PNG encoding failed")
    return buf.tobytes()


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
        from ..render import PairRenderer

        cv2.setNumThreads(1)
        self.spec, self.cfg, self.root = spec, cfg, Path(root)
        self.cam = Camera.from_dict(cam_true)
        self.cal = Camera.from_dict(cam_cal)
        self.pr = PairRenderer(spec, background_rgb=cfg.background_rgb)
        self.labels = {b: 2 + k for k, b in enumerate(self.pr.marker_bodies)}
        self.labels[self.pr.robot.body] = 1
        self.T_base_world = geo.inverse(spec.T_world_base)
        self.clutter = None
        if cfg.clutter:
            from ..render import Clutter, urdf_visual_boxes

            self.clutter = Clutter(self.pr.scene, cfg.seed)
            idx = self.pr.robot.link_index
            self.robot_boxes = []
            for name, box in urdf_visual_boxes(spec.urdf).items():
                if box is None:
                    raise DatasetError(
                        f"{spec.name}: link {name!r} has a visual no box bounds; clutter "
                        "could not be kept off the robot"
                    )
                self.robot_boxes.append((self.pr.robot.body, idx[name], box))

    def _arrange(self, split: str, idx: int, plain: bool) -> None:
        """The image's clutter, from its own stream (the older draws keep their streams),
        placed beyond the robot as posed now; none for ``plain``."""
        if self.clutter is None:
            return
        if plain:
            self.clutter.clear()
            return
        from ..render import robot_extent

        far, low = robot_extent(self.pr.scene, self.robot_boxes, self.cam)
        crng = np.random.default_rng([self.cfg.seed, _SPLIT_CODE[split], int(idx), 11])
        self.clutter.arrange(crng, self.cam, far, low)

    def _finish(self, rgb: np.ndarray, noise: np.ndarray | None, blur: float) -> np.ndarray:
        from ..render import defocus

        return _add_noise(defocus(rgb, blur), noise)

    def run_unpaired(self, idx: int, q: np.ndarray) -> dict:
        """A marker-free image at ``q``: the clean render (clutter, light, blur and noise as
        the labelled splits'), its only file ``unpaired/images/NNNNNN.png``; the record
        holds no configuration, light or label."""
        cfg, cam = self.cfg, self.cam
        t0 = time.perf_counter()
        rng = np.random.default_rng([cfg.seed, _SPLIT_CODE["unpaired"], int(idx)])
        from ..render import Light

        light = random_light(rng) if cfg.randomize_light else Light()
        bg = (
            tuple(int(c) for c in rng.integers(30, 226, 3))
            if cfg.randomize_background
            else tuple(cfg.background_rgb)
        )
        noise = (
            cfg.image_noise_std * rng.standard_normal((cam.height, cam.width, 3), dtype=np.float32)
            if cfg.image_noise_std > 0
            else None
        )
        self.pr.pose(q, markers=False)
        self._arrange("unpaired", idx, plain=False)
        t_r = time.perf_counter()
        clean = self.pr.render(cam, light, 1, bg)
        t_render = time.perf_counter() - t_r
        name = f"{idx:06d}"
        rel = f"unpaired/images/{name}.png"
        data = _png(self._finish(clean.rgb, noise, cfg.blur_sigma_px))
        atomic_write_bytes(self.root / rel, data)
        rec = {
            "id": int(idx),
            "split": "unpaired",
            "files": {rel: _sha256(data)},
            "t_render_s": t_render,
            "t_total_s": time.perf_counter() - t0,
        }
        atomic_write_text(self.root / "records" / "unpaired" / f"{name}.json", json.dumps(rec))
        return rec

    def _seg(self, seg: np.ndarray) -> np.ndarray:
        out = np.zeros(seg.shape, np.uint8)
        for body, lab in self.labels.items():
            out[seg == body] = lab
        return out

    def run(self, split: str, idx: int, q: np.ndarray) -> dict:
        if split == "unpaired":
            return self.run_unpaired(idx, q)
        cfg, cam, spec = self.cfg, self.cam, self.spec
        t0 = time.perf_counter()
        # test_plain: the test image's light (its stream) on the plain scene, no noise or blur
        plain = split == "test_plain"
        rng = np.random.default_rng([cfg.seed, _SPLIT_CODE["test" if plain else split], int(idx)])
        from ..render import Light

        light = random_light(rng) if cfg.randomize_light else Light()
        bg = (
            tuple(int(c) for c in rng.integers(30, 226, 3))
            if cfg.randomize_background
            else tuple(cfg.background_rgb)
        )
        noise = (
            cfg.image_noise_std * rng.standard_normal((cam.height, cam.width, 3), dtype=np.float32)
            if cfg.image_noise_std > 0
            else None
        )
        noise = None if plain else noise
        blur = 0.0 if plain else cfg.blur_sigma_px

        # the clean image first; the marker image is the clean one with the markers' windows
        # rendered over it (render_over: the same frame as a full render, fewer triangles).
        # With s > 1 those windows are rendered at s x and as large as the label windows
        # below (+ 1 px): the marker image comes from their 1x samples, the label windows are
        # cut from them. spec.render_overhead_px is a window render's fixed cost in pixels of
        # a 1x render; at s x, each window pixel costs s**2 of them (merging)
        s = cfg.label_supersample
        T_wm = self.pr.pose(q, markers=False)
        self._arrange(split, idx, plain)
        t_r = time.perf_counter()
        clean = self.pr.render(cam, light, 1, bg)
        self.pr.show_markers(T_wm)
        boxes = self.pr.marker_windows(cam, 5, 0.5) if s > 1 else self.pr.marker_windows(cam)
        wins = merge_windows(boxes, spec.render_overhead_px / s**2)
        marked, canvases = self.pr.render_over(cam, clean, [w for w, _ in wins], light, s)
        t_render = time.perf_counter() - t_r
        img_m = self._finish(marked.rgb, noise, blur)
        det = mk.detect(img_m, spec.aruco_dict)
        known = {m.aruco_id for m in spec.markers}
        det = {i: c for i, c in det.items() if i in known}
        refined = {}
        if s > 1 and det:
            for pad_scale in (0.5, 1.0):  # a marker the first window misses gets a wider one
                todo = {i: c for i, c in det.items() if i not in refined}
                boxes = {
                    i: _window(c, cam.width, cam.height, pad_scale * _side(c) + 4)
                    for i, c in todo.items()
                }
                for win, ids in merge_windows(boxes, spec.render_overhead_px / s**2):
                    x0, y0, w, h = win
                    t_r = time.perf_counter()
                    crop = next(
                        (c for c in (cv.rgb(win) for cv in canvases) if c is not None), None
                    )
                    if crop is None:
                        crop = self.pr.render_window(cam, win, s, light)
                    t_render += time.perf_counter() - t_r
                    crop = self._finish(
                        crop, None if noise is None else noise[y0 : y0 + h, x0 : x0 + w], blur
                    )
                    d2 = mk.detect(crop, spec.aruco_dict)
                    refined.update({i: d2[i] + [x0, y0] for i in ids if i in d2})
        corners_det = {i: refined.get(i, c) for i, c in det.items()}
        img_c = self._finish(clean.rgb, noise, blur)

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
            inside = bool(
                np.all(cuv_true[k] >= 0)
                and np.all(cuv_true[k, :, 0] <= cam.width - 1)
                and np.all(cuv_true[k, :, 1] <= cam.height - 1)
            )
            vis = float((seg_m[poly > 0] == 2 + k).mean()) if n_in else 0.0
            eligible = bool(
                side_px >= cfg.min_side_px
                and normal_deg <= cfg.max_normal_deg
                and vis >= cfg.min_visible_frac
                and inside
                and P_cam[k, 2] > 0
            )
            r = {
                "name": m.name,
                "id": m.aruco_id,
                "uv_true": uv_true[k].tolist(),
                "corners_true_px": cuv_true[k].tolist(),
                "side_px": side_px,
                "normal_deg": normal_deg,
                "visible_frac": vis,
                "eligible": eligible,
                "P_base": geo.transform_points(self.T_base_world, centres_w[k : k + 1])[0].tolist(),
            }
            if m.aruco_id in corners_det:
                c = corners_det[m.aruco_id]
                uv = mk.centre(c, self.cal)
                uv_1x = mk.centre(det[m.aruco_id], self.cal)
                r.update(
                    detected=True,
                    refined=m.aruco_id in refined,
                    uv=uv.tolist(),
                    corners_px=c.tolist(),
                    err_1x_px=float(np.linalg.norm(uv_1x - uv_true[k])),
                    corner_mean_offset_px=float(np.linalg.norm(c.mean(0) - uv)),
                    err_px=float(np.linalg.norm(uv - uv_true[k])),
                )
                kp.append([[float(uv[0]), float(uv[1]), 1]])
                b = cfg.bb_size_px / 2
                boxes.append(
                    [float(uv[0] - b), float(uv[1] - b), float(uv[0] + b), float(uv[1] + b)]
                )
            else:
                r.update(
                    detected=False,
                    refined=False,
                    uv=None,
                    corners_px=None,
                    err_1x_px=None,
                    corner_mean_offset_px=None,
                    err_px=None,
                )
                kp.append([[0.0, 0.0, 0]])  # not found: no fabricated position
                boxes.append([0.0, 0.0, 0.0, 0.0])
            rec_markers.append(r)
        msk = mk.mask((cam.height, cam.width), list(corners_det.values()), cfg.mask_scale)
        if cfg.mask_grow_px > 0:
            g = 2 * cfg.mask_grow_px + 1
            msk = cv2.dilate(msk, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (g, g)))

        name = f"{idx:06d}"
        _check_labels(split, idx, rec_markers, kp, boxes)
        label = {"id": int(idx), "image_rgb": f"{name}.png", "bboxes": boxes, "keypoints": kp}
        # the robot's depth only (clutter too is in the render; without it seg >= 0 is the
        # robot alone, the marker quads being out of view)
        depth_mm10 = (
            np.where(clean.seg == self.pr.robot.body, np.clip(clean.depth * 1e4, 0, 65535), 0)
            .round()
            .astype(np.uint16)
        )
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
        rec = {
            "id": int(idx),
            "split": split,
            "q": [float(v) for v in q],
            "markers": rec_markers,
            "robot_bbox_xywh": bbox,
            "robot_area_px": int(len(robot_px)),
            "light": asdict(light),
            "background_rgb": list(bg),
            "files": sums,
            "t_render_s": t_render,
            "t_total_s": time.perf_counter() - t0,
        }
        atomic_write_text(self.root / "records" / split / f"{name}.json", json.dumps(rec))
        return rec


def _check_labels(split: str, idx: int, rec_markers: list[dict], kp: list, boxes: list) -> None:
    """DatasetError before a pair's files are written when a detected marker's label is not a
    finite pixel (a camera that does not project: a later stage would train on NaN)."""
    for r, k, b in zip(rec_markers, kp, boxes, strict=True):
        vals = [*k[0], *b] + ([v for c in r["corners_px"] for v in c] if r["detected"] else [])
        if not np.all(np.isfinite(vals)):
            raise DatasetError(
                f"{split} pair {idx}: marker {r['name']!r} has a non-finite "
                f"label {k[0]} (corners {r['corners_px']}); the cameras do not "
                "project, nothing of this pair is written"
            )


def _run_pair(worker: _Worker, item: tuple) -> dict:
    split, idx, q = item
    return worker.run(split, idx, np.asarray(q))


def _close_worker(worker: _Worker) -> None:
    worker.pr.close()
