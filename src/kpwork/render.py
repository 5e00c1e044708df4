"""The pybullet scene and rendering through a :class:`~kpwork.camera.Camera`.

pybullet runs in DIRECT mode with its CPU TinyRenderer. OpenGL projections cannot express lens
distortion, so a distorted image is made the way a lens makes it: a pinhole image of a wider
field is rendered (optionally supersampled for anti-aliasing) and resampled at the undistorted
position of every output pixel with ``cv2.remap``. Depth is camera-frame Z in metres (the same
in the pinhole and the distorted image); segmentation holds pybullet body ids (-1 background).
"""

from __future__ import annotations

import functools
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pybullet as pb

from .camera import Camera, depth_from_pybullet_buffer


@dataclass
class Frame:
    """One rendered image.

    rgb : (H, W, 3) uint8. depth : (H, W) float32 camera-frame Z in m (``far`` where empty).
    seg : (H, W) int32 pybullet body id per pixel, -1 for background.
    """

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray


@dataclass
class Light:
    """TinyRenderer lighting: direction (world, towards the light), colour and coefficients."""

    direction: tuple[float, float, float] = (0.3, -0.5, 1.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.4
    specular: float = 0.0
    shadow: bool = False


class Scene:
    """A pybullet DIRECT-mode world that owns its bodies and textures.

    Use as a context manager (``with Scene() as scene: ...``) or call :meth:`close`.
    """

    def __init__(self, background_rgb: tuple[int, int, int] = (255, 255, 255)) -> None:
        self.client = pb.connect(pb.DIRECT)
        self.background_rgb = tuple(int(c) for c in background_rgb)
        self._tmp = Path(tempfile.mkdtemp(prefix="kpwork-scene-"))
        self._n_textures = 0

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None
        shutil.rmtree(self._tmp, ignore_errors=True)

    # ------------------------------------------------------------------ bodies
    def add_sphere(self, radius_m: float, T_world_obj: np.ndarray,
                   rgba: tuple[float, float, float, float] = (1, 0, 0, 1)) -> int:
        """A visual-only sphere; returns its body id."""
        vs = pb.createVisualShape(pb.GEOM_SPHERE, radius=float(radius_m), rgbaColor=list(rgba),
                                  physicsClientId=self.client)
        return self._body(vs, T_world_obj)

    def add_box(self, half_extents_m, T_world_obj: np.ndarray,
                rgba: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1)) -> int:
        vs = pb.createVisualShape(pb.GEOM_BOX, halfExtents=list(map(float, half_extents_m)),
                                  rgbaColor=list(rgba), physicsClientId=self.client)
        return self._body(vs, T_world_obj)

    def add_textured_quad(self, texture_rgb: np.ndarray, size_m: tuple[float, float],
                          T_world_obj: np.ndarray, grid: tuple[int, int] = (1, 1),
                          double_sided: bool = True) -> int:
        """A flat rectangle carrying an image, e.g. a calibration board or a marker.

        The quad spans ``x in [0, size_m[0]]``, ``y in [0, size_m[1]]``, ``z = 0`` of its
        object frame; texture pixel row 0 lies along ``y = 0`` and column 0 along ``x = 0``, so
        seen from the ``-z`` side (OpenCV board convention) the image appears unmirrored.

        ``grid = (nx, ny)`` splits the quad into nx x ny cells. Boards put a vertex on every
        square corner, so their corners are placed by projected vertices whatever the
        renderer's texture interpolation does between them (a precaution: on ChArUco renders
        the measured corner error was the same with one cell and with a cell per square).
        """
        texture_rgb = np.ascontiguousarray(texture_rgb)
        if texture_rgb.ndim != 3 or texture_rgb.shape[2] != 3 or texture_rgb.dtype != np.uint8:
            raise ValueError(f"texture must be (H, W, 3) uint8, got {texture_rgb.shape} "
                             f"{texture_rgb.dtype}")
        w, h = map(float, size_m)
        nx, ny = int(grid[0]), int(grid[1])
        if nx < 1 or ny < 1:
            raise ValueError(f"grid must be >= (1, 1), got {grid}")
        gx, gy = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1))
        fx, fy = gx.ravel(), gy.ravel()
        verts = np.stack([fx * w, fy * h, np.zeros_like(fx)], axis=1).tolist()
        # pybullet's texture v runs from the last image row (v=0) to the first (v=1).
        uvs = np.stack([fx, 1.0 - fy], axis=1).tolist()
        idx = []
        for j in range(ny):
            for i in range(nx):
                a, b = j * (nx + 1) + i, j * (nx + 1) + i + 1
                c, d = a + nx + 1, b + nx + 1
                idx += [a, b, d, a, d, c]
                if double_sided:
                    idx += [a, d, b, a, c, d]
        normals = [[0.0, 0.0, -1.0]] * len(verts)
        vs = pb.createVisualShape(pb.GEOM_MESH, vertices=verts, indices=idx, uvs=uvs,
                                  normals=normals, physicsClientId=self.client)
        body = self._body(vs, T_world_obj)
        self._n_textures += 1
        path = self._tmp / f"tex{self._n_textures}.png"
        cv2.imwrite(str(path), cv2.cvtColor(texture_rgb, cv2.COLOR_RGB2BGR))
        tex = pb.loadTexture(str(path), physicsClientId=self.client)
        pb.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1],
                             physicsClientId=self.client)
        return body

    def set_pose(self, body: int, T_world_obj: np.ndarray) -> None:
        pos, quat = _pose_to_pybullet(T_world_obj)
        pb.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=self.client)

    def remove(self, body: int) -> None:
        pb.removeBody(body, physicsClientId=self.client)

    def _body(self, visual_shape: int, T_world_obj: np.ndarray) -> int:
        if visual_shape < 0:
            raise RuntimeError("pybullet could not create the visual shape")
        pos, quat = _pose_to_pybullet(T_world_obj)
        return pb.createMultiBody(baseMass=0, baseVisualShapeIndex=visual_shape,
                                  basePosition=pos, baseOrientation=quat,
                                  physicsClientId=self.client)

    # ------------------------------------------------------------------ rendering
    def render_pinhole(self, camera: Camera, near: float = 0.02, far: float = 10.0,
                       light: Light | None = None) -> Frame:
        """Render through the pinhole part of ``camera`` (its distortion is ignored)."""
        light = light or Light()
        W, H = camera.width, camera.height
        _, _, rgba, depth_buf, seg = pb.getCameraImage(
            W, H, camera.pybullet_view_matrix(), camera.pybullet_projection_matrix(near, far),
            lightDirection=list(light.direction), lightColor=list(light.color),
            lightAmbientCoeff=light.ambient, lightDiffuseCoeff=light.diffuse,
            lightSpecularCoeff=light.specular, shadow=int(light.shadow),
            renderer=pb.ER_TINY_RENDERER, physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4)[..., :3].copy()
        seg = np.asarray(seg, dtype=np.int32).reshape(H, W)
        depth = depth_from_pybullet_buffer(np.asarray(depth_buf).reshape(H, W), near, far)
        bg = seg < 0
        rgb[bg] = self.background_rgb
        seg[bg] = -1
        depth[bg] = far
        return Frame(rgb=rgb, depth=depth.astype(np.float32), seg=seg)

    def render(self, camera: Camera, supersample: int = 1, near: float = 0.02,
               far: float = 10.0, light: Light | None = None) -> Frame:
        """Render an image as ``camera`` sees it, distortion included.

        Parameters
        ----------
        camera : the camera (pose, K, distortion, size).
        supersample : render at this odd integer factor and average down (anti-aliasing of
            the colour image; depth and segmentation are sampled at the output pixel centres).
        """
        s = int(supersample)
        if s < 1 or s % 2 == 0:
            # odd factors put a hi-res pixel centre exactly on every output pixel centre, so
            # depth and segmentation sampled from the hi-res render are not shifted
            raise ValueError(f"supersample must be an odd integer >= 1, got {supersample}")
        if not camera.has_distortion:
            if s == 1:
                return self.render_pinhole(camera, near, far, light)
            hi = self.render_pinhole(camera.scaled(s), near, far, light)
            rgb = cv2.resize(hi.rgb, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
            c = s // 2  # hi-res pixel s*i + s//2 has its centre on output pixel centre i
            return Frame(rgb=rgb, depth=hi.depth[c::s, c::s].copy(), seg=hi.seg[c::s, c::s].copy())
        pin, maps_hi, maps_lo = _distortion_maps(_camera_key(camera), s)
        frame = self.render_pinhole(pin.copy(T_cam_world=camera.T_cam_world), near, far, light)
        rgb_hi = cv2.remap(frame.rgb, *maps_hi, interpolation=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=self.background_rgb)
        rgb = rgb_hi if s == 1 else cv2.resize(rgb_hi, (camera.width, camera.height),
                                               interpolation=cv2.INTER_AREA)
        depth = cv2.remap(frame.depth, *maps_lo, interpolation=cv2.INTER_NEAREST,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=far)
        seg = cv2.remap(frame.seg.astype(np.float32), *maps_lo, interpolation=cv2.INTER_NEAREST,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=-1).astype(np.int32)
        return Frame(rgb=rgb, depth=depth, seg=seg)

    def render_window(self, camera: Camera, window: tuple[int, int, int, int],
                      supersample: int = 3, near: float = 0.02, far: float = 10.0,
                      light: Light | None = None) -> np.ndarray:
        """RGB of the window ``(x0, y0, w, h)`` of :meth:`render`'s image, (h, w, 3) uint8.

        The same samples as the full render (the full image's remap tables, sliced), but
        pybullet rasterises only the part of the pinhole canvas the window needs: a cheap way
        to supersample a small region, e.g. around a marker.
        """
        s = int(supersample)
        if s < 1 or s % 2 == 0:
            raise ValueError(f"supersample must be an odd integer >= 1, got {supersample}")
        x0, y0, w, h = (int(v) for v in window)
        if w < 1 or h < 1 or x0 < 0 or y0 < 0 or x0 + w > camera.width or y0 + h > camera.height:
            raise ValueError(f"window {window} is not inside the {camera.width}x{camera.height} "
                             "image")
        if camera.has_distortion:
            pin, maps_hi, _ = _distortion_maps(_camera_key(camera), s)
            mx = maps_hi[0][y0 * s:(y0 + h) * s, x0 * s:(x0 + w) * s]
            my = maps_hi[1][y0 * s:(y0 + h) * s, x0 * s:(x0 + w) * s]
        else:
            pin = camera.scaled(s)
            mx, my = np.meshgrid(np.arange(x0 * s, (x0 + w) * s, dtype=np.float32),
                                 np.arange(y0 * s, (y0 + h) * s, dtype=np.float32))
        bx0, by0 = max(int(np.floor(mx.min())) - 2, 0), max(int(np.floor(my.min())) - 2, 0)
        bx1 = min(int(np.ceil(mx.max())) + 2, pin.width - 1)
        by1 = min(int(np.ceil(my.max())) + 2, pin.height - 1)
        sub = pin.crop(bx0, by0, bx1 - bx0 + 1, by1 - by0 + 1).copy(
            T_cam_world=camera.T_cam_world)
        frame = self.render_pinhole(sub, near, far, light)
        rgb_hi = cv2.remap(frame.rgb, mx - bx0, my - by0, interpolation=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=self.background_rgb)
        return rgb_hi if s == 1 else cv2.resize(rgb_hi, (w, h), interpolation=cv2.INTER_AREA)


def _camera_key(camera: Camera) -> tuple:
    return (tuple(camera.K.ravel()), tuple(camera.dist), camera.width, camera.height)


@functools.lru_cache(maxsize=16)
def _distortion_maps(key: tuple, s: int):  # cached per intrinsics, pose-free
    """Pinhole render camera and remap tables for a distorted camera (cached per intrinsics).

    Returns ``(pinhole_camera, (map_x, map_y) at s x output size, (map_x, map_y) at output
    size)``; maps hold coordinates in the pinhole render's pixels. The pose is not part of the
    key: the caller gives the returned pinhole camera its own pose (a copy, the cache is shared).
    """
    K = np.array(key[0]).reshape(3, 3)
    cam = Camera(K=K, dist=np.array(key[1]), width=key[2], height=key[3])
    W, H = cam.width, cam.height

    def centres(n: int, f: int) -> np.ndarray:
        return (np.arange(n * f) + 0.5) / f - 0.5  # output pixel coords of hi-res centres

    def exact(us: np.ndarray, vs: np.ndarray) -> np.ndarray:
        u, v = np.meshgrid(us, vs)
        uv = cam.undistort(np.stack([u, v], axis=-1))
        if np.isnan(uv).any():
            raise ValueError(f"distortion {cam.dist} is not invertible over the image; "
                             "cannot render it")
        return uv

    def undist(f: int) -> tuple[np.ndarray, np.ndarray]:
        if f == 1:
            uv = exact(centres(W, 1), centres(H, 1))
            return uv[..., 0], uv[..., 1]
        # the undistortion field is smooth: solve it exactly on the pixel grid (plus a border)
        # and evaluate a bicubic spline of it at the f x f sub-pixel samples, instead of
        # solving every sample (5 s at 3x 640x480); the difference is measured in
        # tests/test_render_maps.py
        from scipy.interpolate import RectBivariateSpline

        b = 3
        xs, ys = np.arange(-b, W + b, dtype=float), np.arange(-b, H + b, dtype=float)
        uv = exact(xs, ys)
        cu, cv = centres(W, f), centres(H, f)
        su = RectBivariateSpline(ys, xs, uv[..., 0] - xs[None, :])(cv, cu)  # small offsets
        sv = RectBivariateSpline(ys, xs, uv[..., 1] - ys[:, None])(cv, cu)
        return su + cu[None, :], sv + cv[:, None]

    u_hi, v_hi = undist(s)
    # pinhole canvas (in output pixel units) that covers every undistorted sample, plus a margin
    lo_x, hi_x = np.floor(u_hi.min()) - 2, np.ceil(u_hi.max()) + 2
    lo_y, hi_y = np.floor(v_hi.min()) - 2, np.ceil(v_hi.max()) + 2
    Kp = K.copy()
    Kp[0, 2] -= lo_x
    Kp[1, 2] -= lo_y
    pin = Camera(K=Kp, width=int(hi_x - lo_x + 1), height=int(hi_y - lo_y + 1)).scaled(s)

    def to_pin(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # output-pixel coordinates -> pixel coordinates of the s-times pinhole render
        return ((s * (u - lo_x + 0.5) - 0.5).astype(np.float32),
                (s * (v - lo_y + 0.5) - 0.5).astype(np.float32))

    u_lo, v_lo = undist(1)
    # depth and segmentation take the nearest pinhole sample; the maps are rounded here so
    # that the nearest-sample rule is ours (np.round), not an implementation detail of remap
    near = tuple(np.round(m).astype(np.float32) for m in to_pin(u_lo, v_lo))
    return pin, to_pin(u_hi, v_hi), near


def _pose_to_pybullet(T_world_obj: np.ndarray) -> tuple[list[float], list[float]]:
    from scipy.spatial.transform import Rotation

    T = np.asarray(T_world_obj, dtype=float)
    q = Rotation.from_matrix(T[:3, :3]).as_quat()  # (x, y, z, w), pybullet's order
    return T[:3, 3].tolist(), q.tolist()



# ---------------------------------------------------------------------- robots with markers
_HIDDEN = np.eye(4)
_HIDDEN[:3, 3] = (0.0, 0.0, -1000.0)  # where a marker goes when the clean image is rendered


class PairRenderer:
    """Renders a robot with its ArUco markers and, for the same configuration, without them.

    One pybullet client holds the robot and one textured quad per marker. For the clean image
    the quads are moved far out of view; nothing else changes between the two renders, so the
    clean image is the exact ground truth of what the markers hide.
    """

    def __init__(self, spec, background_rgb=(96, 104, 112), cell_px: int = 16) -> None:
        from . import markers as mk
        from .robots import PybulletRobot

        self.scene = Scene(background_rgb)
        self.spec = spec
        self.robot = PybulletRobot(spec, self.scene.client)
        self.marker_bodies: list[int] = []
        self._T_centre_quad = []
        for m in spec.markers:
            tex = mk.texture(m.aruco_id, spec.aruco_dict, m.border_cells, cell_px)
            side = mk.quad_side(m.side_m, spec.aruco_dict, m.border_cells)
            cells = tex.shape[0] // cell_px
            body = self.scene.add_textured_quad(tex, (side, side), _HIDDEN, grid=(cells, cells))
            T = np.eye(4)
            T[:2, 3] = -side / 2  # the quad's origin is its corner; the marker frame its centre
            self.marker_bodies.append(body)
            self._T_centre_quad.append(T)

    def __enter__(self) -> PairRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.scene.close()

    def pose(self, q: np.ndarray, markers: bool = True) -> np.ndarray:
        """Pose the robot and (or, with ``markers=False``, hide) its markers.

        Returns the (M, 4, 4) world poses of the marker centres.
        """
        self.robot.set_q(q)
        T_wm = self.robot.T_world_markers()
        self.show_markers(T_wm if markers else None)
        return T_wm

    def show_markers(self, T_world_markers: np.ndarray | None) -> None:
        """Put the marker quads at these centre poses, or out of view for ``None``."""
        for k, body in enumerate(self.marker_bodies):
            T = _HIDDEN if T_world_markers is None else T_world_markers[k] @ self._T_centre_quad[k]
            self.scene.set_pose(body, T)

    def render(self, camera: Camera, light: Light | None = None, supersample: int = 1,
               background_rgb: tuple[int, int, int] | None = None) -> Frame:
        """Render the scene as it is posed now (see :meth:`pose`)."""
        if background_rgb is not None:
            self.scene.background_rgb = tuple(int(c) for c in background_rgb)
        return self.scene.render(camera, supersample=supersample, light=light)

    def render_window(self, camera: Camera, window, supersample: int = 3,
                      light: Light | None = None) -> np.ndarray:
        """RGB of a window of the image as posed now; see :meth:`Scene.render_window`."""
        return self.scene.render_window(camera, window, supersample, light=light)
