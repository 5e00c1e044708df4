"""Resampling a pinhole canvas through the lens: window renders (:class:`Canvas`), remap tables
cached per intrinsics, and the canvases' alignment."""

from __future__ import annotations

import functools

import cv2
import numpy as np

from ..camera import Camera
from .frame import Frame


class Canvas:
    """A window render: part of the pinhole canvas of :meth:`Scene.render` at ``s`` x,
    rasterised once, from which image windows inside it are resampled exactly as the full
    render resamples its canvas (the same remap tables, sliced)."""

    def __init__(
        self,
        camera: Camera,
        s: int,
        origin: tuple[int, int],
        frame: Frame,
        background_rgb,
        far: float,
    ) -> None:
        self.camera, self.s, self.origin, self.pinhole = camera, s, origin, frame
        self.background_rgb, self.far = tuple(background_rgb), far

    def _inside(self, mx: np.ndarray, my: np.ndarray) -> bool:
        """Whether bilinear samples at canvas coordinates (mx, my) lie in this crop."""
        h, w = self.pinhole.seg.shape
        return bool(
            mx.min() >= 0
            and my.min() >= 0
            and np.floor(mx.max()) + 1 <= w - 1
            and np.floor(my.max()) + 1 <= h - 1
        )

    def rgb(self, window) -> np.ndarray | None:
        """The window's colour as :meth:`Scene.render_window` at ``s`` gives it, or None when
        this canvas does not hold the window."""
        x0, y0, w, h = (int(v) for v in window)
        _, mx, my, _, _ = _window_maps(self.camera, window, self.s)
        mx, my = mx - self.origin[0], my - self.origin[1]
        if not self._inside(mx, my):
            return None
        rgb = cv2.remap(
            self.pinhole.rgb,
            mx,
            my,
            interpolation=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=self.background_rgb,
        )
        return rgb if self.s == 1 else cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)

    def frame(self, window, bodies: np.ndarray | None = None) -> tuple[Frame, np.ndarray | None]:
        """The window's 1x frame (from the canvas' 1x samples) and, with ``bodies``, where its
        colour interpolates a sample that shows one of them. A window the canvas does not hold
        is an error."""
        s, (ox, oy) = self.s, self.origin
        pin1, mx, my, nx, ny = _window_maps(self.camera, window, 1)
        if s == 1:
            rgb, dep, seg = self.pinhole.rgb, self.pinhole.depth, self.pinhole.seg
            gx, gy = ox, oy  # 1x canvas pixel of the crop's first row and column
        else:
            pin = _window_maps(self.camera, window, s)[0]
            d = _canvas_offset(pin1, pin, s)
            c = s // 2
            # 1x canvas pixel X sits at s (X + d) + c of the s x canvas
            gx, gy = -((ox - c - s * d[0]) // -s), -((oy - c - s * d[1]) // -s)
            px, py = s * (gx + d[0]) + c - ox, s * (gy + d[1]) + c - oy
            rgb = self.pinhole.rgb[py::s, px::s]
            dep, seg = self.pinhole.depth[py::s, px::s], self.pinhole.seg[py::s, px::s]
        mx, my, nx, ny = mx - gx, my - gy, nx - gx, ny - gy
        hh, ww = seg.shape
        if not (
            self._inside(mx, my)
            and nx.min() >= 0
            and ny.min() >= 0
            and nx.max() <= ww - 1
            and ny.max() <= hh - 1
        ):
            raise ValueError(f"window {window} is not inside this canvas")
        out = Frame(
            rgb=cv2.remap(
                rgb,
                mx,
                my,
                interpolation=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=self.background_rgb,
            ),
            depth=cv2.remap(
                dep,
                nx,
                ny,
                interpolation=cv2.INTER_NEAREST,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=self.far,
            ),
            seg=cv2.remap(
                seg.astype(np.float32),
                nx,
                ny,
                interpolation=cv2.INTER_NEAREST,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=-1,
            ).astype(np.int32),
        )
        reach = None
        if bodies is not None:
            # remap interpolates a float image with the same quantised weights as the colour,
            # so a pixel is > 0 here exactly when a body's sample enters its colour
            m = np.isin(seg, bodies).astype(np.float32)
            reach = (
                cv2.remap(
                    m,
                    mx,
                    my,
                    interpolation=cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT,
                    borderValue=0,
                )
                > 0
            )
        return out, reach


def _window_maps(camera: Camera, window, s: int):
    """(full pinhole canvas at s x, colour maps x, y at s x the window's size, nearest-sample
    maps x, y at its size) of the window ``(x0, y0, w, h)``; maps in the canvas' pixels."""
    x0, y0, w, h = (int(v) for v in window)
    if w < 1 or h < 1 or x0 < 0 or y0 < 0 or x0 + w > camera.width or y0 + h > camera.height:
        raise ValueError(f"window {window} is not inside the {camera.width}x{camera.height} image")
    if camera.has_distortion:
        pin, maps_hi, maps_lo = _distortion_maps(_camera_key(camera), s)
        return (
            pin,
            maps_hi[0][y0 * s : (y0 + h) * s, x0 * s : (x0 + w) * s],
            maps_hi[1][y0 * s : (y0 + h) * s, x0 * s : (x0 + w) * s],
            maps_lo[0][y0 : y0 + h, x0 : x0 + w],
            maps_lo[1][y0 : y0 + h, x0 : x0 + w],
        )
    mx, my = np.meshgrid(
        np.arange(x0 * s, (x0 + w) * s, dtype=np.float32),
        np.arange(y0 * s, (y0 + h) * s, dtype=np.float32),
    )
    c = s // 2  # hi-res pixel s*i + s//2 has its centre on output pixel centre i
    return camera.scaled(s), mx, my, mx[c::s, c::s], my[c::s, c::s]


def _canvas_offset(pin1: Camera, pin: Camera, s: int) -> tuple[int, int]:
    """(dx, dy): the 1x canvas' origin minus the s x canvas' origin, in output pixels (both
    are whole pixels: 1x canvas pixel X is output coordinate X + origin)."""
    o1 = pin1.K[:2, 2]
    o = (pin.K[:2, 2] + 0.5) / s - 0.5
    d = o - o1  # the canvases' principal points, in output pixels relative to each origin
    r = np.round(d)
    if np.abs(d - r).max() > 1e-6:
        raise ValueError("the 1x and s x canvases are not aligned on whole pixels")
    return int(r[0]), int(r[1])


def nearest_remap(camera: Camera) -> tuple[Camera, tuple[np.ndarray, np.ndarray] | None]:
    """The pinhole canvas a distorted ``camera``'s frames are rasterised on (with the
    camera's pose) and the output-size nearest-sample remap tables (map_x, map_y) from it, as
    :meth:`Scene.render` uses for segmentation; ``(camera, None)`` without distortion."""
    if not camera.has_distortion:
        return camera, None
    pin, _, maps = _distortion_maps(_camera_key(camera), 1)
    return pin.copy(T_cam_world=camera.T_cam_world), maps


def _camera_key(camera: Camera) -> tuple:
    return (tuple(camera.K.ravel()), tuple(camera.dist), camera.width, camera.height)


@functools.lru_cache(maxsize=4)
def _undistorted_grid(key: tuple, border: int) -> np.ndarray:
    """(H + 2 border, W + 2 border, 2): the undistorted position of every output pixel centre,
    and of a border around the image, solved exactly; shared by the maps of every factor (each
    solve of the ~0.3 M points took 0.3 s, four of them per worker)."""
    cam = Camera(
        K=np.array(key[0]).reshape(3, 3), dist=np.array(key[1]), width=key[2], height=key[3]
    )
    u, v = np.meshgrid(
        np.arange(-border, cam.width + border, dtype=float),
        np.arange(-border, cam.height + border, dtype=float),
    )
    uv = cam.undistort(np.stack([u, v], axis=-1))
    if np.isnan(uv).any():
        raise ValueError(
            f"distortion {cam.dist} is not invertible over the image; cannot render it"
        )
    return uv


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

    b = 3
    uv_grid = _undistorted_grid(key, b)  # every pixel centre and a border, solved exactly

    def undist(f: int) -> tuple[np.ndarray, np.ndarray]:
        if f == 1:
            uv = uv_grid[b : b + H, b : b + W]
            return uv[..., 0], uv[..., 1]
        # the undistortion field is smooth: solve it exactly on the pixel grid (plus a border)
        # and evaluate a bicubic spline of it at the f x f sub-pixel samples, instead of
        # solving every sample (5 s at 3x 640x480); the difference is measured in
        # tests/test_render_maps.py
        from scipy.interpolate import RectBivariateSpline

        xs, ys = np.arange(-b, W + b, dtype=float), np.arange(-b, H + b, dtype=float)
        cu, cv = centres(W, f), centres(H, f)
        su = RectBivariateSpline(ys, xs, uv_grid[..., 0] - xs[None, :])(cv, cu)  # small offsets
        sv = RectBivariateSpline(ys, xs, uv_grid[..., 1] - ys[:, None])(cv, cu)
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
        return (
            (s * (u - lo_x + 0.5) - 0.5).astype(np.float32),
            (s * (v - lo_y + 0.5) - 0.5).astype(np.float32),
        )

    u_lo, v_lo = undist(1)
    # depth and segmentation take the nearest pinhole sample; the maps are rounded here so
    # that the nearest-sample rule is ours (np.round), not an implementation detail of remap
    near = tuple(np.round(m).astype(np.float32) for m in to_pin(u_lo, v_lo))
    return pin, to_pin(u_hi, v_hi), near
