"""Object renders and seed 003's copy-paste compositing, written as COCO instance annotations.

Objects come from ``pybullet_data`` (a URDF, or a bare mesh for the bunny), each scaled so that
its bounding box has one diagonal (``diameter_m``) and placed with its box centre at the world
origin. Cameras sit on a sphere around it and look at the origin (OpenCV convention, image up
towards world +z), as the turntable sequences of seed 003's data did. Each object lives in its
own pybullet DIRECT client (a :class:`kpwork.render.Scene`), so a render holds one object.

Compositing follows seed 003's Algorithm 1: the first single-object image is the background
(with its own object as the first instance); each further object is cut out by its mask, scaled,
placed at random and pasted over, and the masks of the earlier instances lose the pixels it
covers. Masks go to COCO's run-length encoding through ``pycocotools.mask`` and are scored by
``pycocotools.cocoeval.COCOeval``.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pybullet as pb
import pybullet_data
from pycocotools import mask as mask_util

from . import geometry as geo
from .camera import Camera
from .render import Light, Scene

#: object name -> file under pybullet_data (a ``.urdf`` is loaded whole, an ``.obj`` as a mesh)
OBJECT_FILES = {
    "duck": "duck_vhacd.urdf",
    "teddy": "teddy_vhacd.urdf",
    "lego": "lego/lego.urdf",
    "soccerball": "soccerball.urdf",
    "bunny": "bunny.obj",
}
#: colour of the meshes that carry none (the bunny); rgba
_MESH_RGBA = (0.75, 0.55, 0.4, 1.0)


def object_file(name: str) -> Path:
    """The pybullet_data file of object ``name``: a key of :data:`OBJECT_FILES` or
    ``random_NNN`` (``random_urdfs/NNN/NNN.urdf``). Raises ``ValueError`` naming the object."""
    root = Path(pybullet_data.getDataPath())
    if name.startswith("random_"):
        num = name[len("random_") :]
        path = root / "random_urdfs" / num / f"{num}.urdf"
    elif name in OBJECT_FILES:
        path = root / OBJECT_FILES[name]
    else:
        raise ValueError(f"unknown object {name!r}: one of {sorted(OBJECT_FILES)} or random_NNN")
    if not path.exists():
        raise ValueError(f"object {name!r}: {path} is not in pybullet_data")
    return path


@dataclass
class View:
    """One object render.

    rgb : (H, W, 3) uint8, background filled. depth : (H, W) float32 camera Z in m (far where
    empty). mask : (H, W) bool, the object's pixels. T_world_cam : (4, 4). cls : class index.
    """

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    T_world_cam: np.ndarray
    cls: int


def intrinsics(image_px: int, fov_deg: float) -> np.ndarray:
    """(3, 3) K of a square pinhole image ``image_px`` wide with horizontal field ``fov_deg``,
    principal point at the image centre (pixel-centre convention: (W - 1) / 2)."""
    f = 0.5 * image_px / np.tan(np.radians(fov_deg) / 2)
    c = (image_px - 1) / 2
    return np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])


def sphere_pose(radius_m: float, azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """``T_world_cam`` of a camera on the sphere of ``radius_m`` about the origin at the given
    azimuth (about world z from +x) and elevation, facing the origin."""
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    eye = radius_m * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    return geo.look_at(eye, np.zeros(3))


def sample_pair(
    rng: np.random.Generator,
    radius_m: float,
    elevation_deg: tuple[float, float],
    max_dazimuth_deg: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(T_W_L, T_W_R): two cameras on the sphere, the first at a uniform azimuth, the second
    within ``max_dazimuth_deg`` of it; both elevations uniform in ``elevation_deg``."""
    az = rng.uniform(0, 360)
    e1, e2 = rng.uniform(*elevation_deg, size=2)
    daz = rng.uniform(-max_dazimuth_deg, max_dazimuth_deg)
    return sphere_pose(radius_m, az, e1), sphere_pose(radius_m, az + daz, e2)


def background(rng: np.random.Generator, size_px: int) -> np.ndarray:
    """(size, size, 3) uint8 table-like backdrop: a smooth random colour field with grain."""
    coarse = rng.uniform(40, 220, size=(3, 3, 3)).astype(np.float32)
    field = cv2.resize(coarse, (size_px, size_px), interpolation=cv2.INTER_CUBIC)
    grain = rng.normal(0, 6, size=(size_px, size_px, 1)).astype(np.float32)
    return np.clip(field + grain, 0, 255).astype(np.uint8)


class ObjectRenderer:
    """Renders the named objects, one pybullet client each. Use as a context manager.

    Parameters
    ----------
    names : object names (:func:`object_file`); the class index of ``names[i]`` is ``i``.
    diameter_m : every object is scaled to this bounding-box diagonal.
    image_px, fov_deg : square image size and horizontal field of view.
    """

    def __init__(
        self,
        names: list[str],
        diameter_m: float,
        image_px: int,
        fov_deg: float,
        light: Light | None = None,
    ) -> None:
        self.names = list(names)
        self.diameter_m = float(diameter_m)
        self.K = intrinsics(image_px, fov_deg)
        self.image_px = int(image_px)
        self.light = light or Light(direction=(0.4, -0.3, 1.0), ambient=0.55, diffuse=0.6)
        self.scenes: list[Scene] = []
        self.bodies: list[int] = []
        try:
            for name in self.names:
                self._load(name)
        except Exception:
            self.close()
            raise

    def _load(self, name: str) -> None:
        path = object_file(name)
        scene = Scene()
        self.scenes.append(scene)
        c = scene.client
        with contextlib.redirect_stdout(io.StringIO()):
            if path.suffix == ".urdf":
                body = pb.loadURDF(str(path), physicsClientId=c)
            else:
                body = self._mesh_body(path, 1.0, c)
        lo, hi = self._visual_box(body, c)
        scale = self.diameter_m / float(np.linalg.norm(hi - lo))
        pb.removeBody(body, physicsClientId=c)
        with contextlib.redirect_stdout(io.StringIO()):
            if path.suffix == ".urdf":
                body = pb.loadURDF(str(path), globalScaling=scale, physicsClientId=c)
            else:
                body = self._mesh_body(path, scale, c)
        lo, hi = self._visual_box(body, c)
        pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        pb.resetBasePositionAndOrientation(
            body, list(np.asarray(pos) - (lo + hi) / 2), quat, physicsClientId=c
        )
        self.bodies.append(body)

    @staticmethod
    def _mesh_body(path: Path, scale: float, client: int) -> int:
        """A static body of a bare mesh; its collision shape is the same mesh, so that pybullet
        reports its bounding box."""
        kw = dict(fileName=str(path), meshScale=[scale] * 3, physicsClientId=client)
        vs = pb.createVisualShape(pb.GEOM_MESH, rgbaColor=_MESH_RGBA, **kw)
        cs = pb.createCollisionShape(pb.GEOM_MESH, **kw)
        return pb.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=cs, baseVisualShapeIndex=vs, physicsClientId=client
        )

    @staticmethod
    def _visual_box(body: int, client: int) -> tuple[np.ndarray, np.ndarray]:
        """World box of the body's collision geometry (pybullet's AABB), which holds its visual
        mesh closely for these objects; used for the scale and the centre only."""
        lo, hi = pb.getAABB(body, -1, physicsClientId=client)
        lo, hi = np.asarray(lo), np.asarray(hi)
        if not np.all(hi - lo > 1e-6):
            raise ValueError(f"body {body} has no bounding box in pybullet")
        return lo, hi

    def __enter__(self) -> ObjectRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        for s in self.scenes:
            s.close()
        self.scenes, self.bodies = [], []

    def camera(self, T_world_cam: np.ndarray) -> Camera:
        return Camera(
            K=self.K,
            width=self.image_px,
            height=self.image_px,
            T_cam_world=geo.inverse(T_world_cam),
        )

    def render(
        self, cls: int, T_world_cam: np.ndarray, rng: np.random.Generator, far_m: float = 10.0
    ) -> View:
        """Object ``cls`` seen from ``T_world_cam`` over a :func:`background` drawn from
        ``rng``."""
        frame = self.scenes[cls].render_pinhole(
            self.camera(T_world_cam), near=0.02, far=far_m, light=self.light
        )
        mask = frame.seg == self.bodies[cls]
        rgb = background(rng, self.image_px)
        rgb[mask] = frame.rgb[mask]
        return View(rgb=rgb, depth=frame.depth, mask=mask, T_world_cam=T_world_cam, cls=cls)


# ---------------------------------------------------------------------- Algorithm 1
@dataclass
class Composite:
    """One copy-paste image: rgb (H, W, 3) uint8; masks (n, H, W) bool, visible pixels of
    each instance after the later pastes; classes (n,) int; the instances left after the
    ``min_area_px`` filter, in paste order."""

    rgb: np.ndarray
    masks: np.ndarray
    classes: np.ndarray


def paste(
    canvas: np.ndarray,
    masks: list[np.ndarray],
    rgb: np.ndarray,
    mask: np.ndarray,
    scale: float,
    x0: int,
    y0: int,
) -> np.ndarray:
    """Paste the masked pixels of ``rgb`` (cut to the mask's box, resized by ``scale``) with
    their top-left corner at (x0, y0) of ``canvas`` (in place; parts off the canvas are cut),
    remove them from every mask in ``masks`` and return the pasted instance's (H, W) mask."""
    ys, xs = np.nonzero(mask)
    if ys.size == 0:
        raise ValueError("paste: the object mask is empty")
    crop = slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1)
    obj, m = rgb[crop], mask[crop].astype(np.uint8)
    h = max(1, round(obj.shape[0] * scale))
    w = max(1, round(obj.shape[1] * scale))
    obj = cv2.resize(obj, (w, h), interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    m = cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST).astype(bool)
    H, W = canvas.shape[:2]
    out = np.zeros((H, W), bool)
    ya, xa = max(y0, 0), max(x0, 0)
    yb, xb = min(y0 + h, H), min(x0 + w, W)
    if ya >= yb or xa >= xb:
        return out
    out[ya:yb, xa:xb] = m[ya - y0 : yb - y0, xa - x0 : xb - x0]
    canvas[out] = obj[ya - y0 : yb - y0, xa - x0 : xb - x0][out[ya:yb, xa:xb]]
    for k in masks:
        k &= ~out
    return out


def composite(
    views: list[View], rng: np.random.Generator, scale_range: tuple[float, float], min_area_px: int
) -> Composite:
    """Seed 003's Algorithm 1 over ``views``: ``views[0]`` is the background and first
    instance, each later view's object is pasted at a random scale in ``scale_range`` and a
    random place that keeps it inside the image; instances left with fewer than
    ``min_area_px`` visible pixels are dropped (fully occluded ones included)."""
    if not views:
        raise ValueError("composite needs at least one view")
    canvas = views[0].rgb.copy()
    masks = [views[0].mask.copy()]
    H, W = canvas.shape[:2]
    for v in views[1:]:
        ys, xs = np.nonzero(v.mask)
        s = rng.uniform(*scale_range)
        h = round((ys.max() - ys.min() + 1) * s)
        w = round((xs.max() - xs.min() + 1) * s)
        y0 = int(rng.integers(0, max(H - h, 0) + 1))
        x0 = int(rng.integers(0, max(W - w, 0) + 1))
        masks.append(paste(canvas, masks, v.rgb, v.mask, s, x0, y0))
    keep = [i for i, m in enumerate(masks) if m.sum() >= min_area_px]
    cls = np.array([views[i].cls for i in keep], int)
    ms = np.stack([masks[i] for i in keep]) if keep else np.zeros((0, H, W), bool)
    return Composite(rgb=canvas, masks=ms, classes=cls)


# ---------------------------------------------------------------------- COCO
def encode(mask: np.ndarray) -> dict:
    """COCO RLE of an (H, W) bool mask, ``counts`` as str (JSON-ready)."""
    rle = mask_util.encode(np.asfortranarray(mask.astype(np.uint8)))
    rle["counts"] = rle["counts"].decode("ascii")
    return rle


def decode(rle: dict) -> np.ndarray:
    """(H, W) bool mask of a COCO RLE (``counts`` str or bytes)."""
    return mask_util.decode(decode_rle(rle)).astype(bool)


def coco_ground_truth(
    masks_per_image: list[np.ndarray],
    classes_per_image: list[np.ndarray],
    class_names: list[str],
    size_px: tuple[int, int],
) -> dict:
    """A COCO instances dataset: image i has the (n, H, W) masks and (n,) classes given; every
    annotation is an RLE with its area and box from ``pycocotools.mask``; category ids are
    class index + 1."""
    H, W = size_px
    images, anns = [], []
    for i, (ms, cs) in enumerate(zip(masks_per_image, classes_per_image, strict=True)):
        images.append({"id": i + 1, "width": W, "height": H, "file_name": f"{i:06d}.png"})
        for m, c in zip(ms, cs, strict=True):
            rle = encode(m)
            anns.append(
                {
                    "id": len(anns) + 1,
                    "image_id": i + 1,
                    "category_id": int(c) + 1,
                    "segmentation": rle,
                    "area": float(mask_util.area(decode_rle(rle))),
                    "bbox": [float(b) for b in mask_util.toBbox(decode_rle(rle))],
                    "iscrowd": 0,
                }
            )
    cats = [{"id": k + 1, "name": n} for k, n in enumerate(class_names)]
    return {"images": images, "annotations": anns, "categories": cats}


def decode_rle(rle: dict) -> dict:
    """The RLE with ``counts`` as bytes, as pycocotools' C functions take it."""
    r = dict(rle)
    if isinstance(r["counts"], str):
        r["counts"] = r["counts"].encode("ascii")
    return r


def coco_results(
    image_index: int, masks: np.ndarray, classes: np.ndarray, scores: np.ndarray
) -> list[dict]:
    """COCO result entries (segmentation and box) of one image's predicted instances
    (0-based ``image_index``, as :func:`coco_ground_truth` numbers images)."""
    out = []
    for m, c, s in zip(masks, classes, scores, strict=True):
        rle = encode(m)
        out.append(
            {
                "image_id": image_index + 1,
                "category_id": int(c) + 1,
                "score": float(s),
                "segmentation": rle,
                "bbox": [float(b) for b in mask_util.toBbox(decode_rle(rle))],
            }
        )
    return out


COCO_STAT_NAMES = (
    "ap",
    "ap50",
    "ap75",
    "ap_small",
    "ap_medium",
    "ap_large",
    "ar1",
    "ar10",
    "ar100",
    "ar_small",
    "ar_medium",
    "ar_large",
)


def coco_evaluate(gt: dict, results: list[dict], iou_type: str) -> dict[str, float]:
    """COCOeval's twelve summary numbers (:data:`COCO_STAT_NAMES`; -1 where a size class has
    no instance) for ``iou_type`` ``"segm"`` or ``"bbox"``; its printout is swallowed."""
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    if iou_type not in ("segm", "bbox"):
        raise ValueError(f"iou_type must be 'segm' or 'bbox', got {iou_type!r}")
    with contextlib.redirect_stdout(io.StringIO()):
        coco = COCO()
        coco.dataset = {k: list(v) for k, v in gt.items()}
        coco.createIndex()
        if not results:
            return dict.fromkeys(COCO_STAT_NAMES, 0.0)
        res = [{**r, "segmentation": decode_rle(r["segmentation"])} for r in results]
        dt = coco.loadRes(res)
        ev = COCOeval(coco, dt, iou_type)
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return dict(zip(COCO_STAT_NAMES, (float(x) for x in ev.stats), strict=True))
