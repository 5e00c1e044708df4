"""The pybullet DIRECT-mode :class:`Scene`: bodies, textured quads, culling, and renders of the
whole image, of windows and of bodies over a base frame."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pybullet as pb

from ..camera import Camera, depth_from_pybullet_buffer
from .frame import Frame, Light
from .maps import Canvas, _camera_key, _canvas_offset, _distortion_maps, _window_maps


class Scene:
    """A pybullet DIRECT-mode world that owns its bodies and textures.

    Use as a context manager (``with Scene() as scene: ...``) or call :meth:`close`.
    """

    def __init__(self, background_rgb: tuple[int, int, int] = (255, 255, 255)) -> None:
        self.client = pb.connect(pb.DIRECT)
        self.background_rgb = tuple(int(c) for c in background_rgb)
        self._tmp = Path(tempfile.mkdtemp(prefix="kpwork-scene-"))
        self._n_textures = 0
        # (body, link, (8, 3) bounding-box corners in the link frame, rgba): visual shapes that
        # a render skips when they lie outside its canvas (see add_cullable)
        self._cullable: list[tuple[int, int, np.ndarray, list[float]]] = []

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
    def add_sphere(
        self,
        radius_m: float,
        T_world_obj: np.ndarray,
        rgba: tuple[float, float, float, float] = (1, 0, 0, 1),
    ) -> int:
        """A visual-only sphere; returns its body id."""
        vs = pb.createVisualShape(
            pb.GEOM_SPHERE,
            radius=float(radius_m),
            rgbaColor=list(rgba),
            physicsClientId=self.client,
        )
        return self._body(vs, T_world_obj)

    def add_box(
        self,
        half_extents_m,
        T_world_obj: np.ndarray,
        rgba: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1),
    ) -> int:
        vs = pb.createVisualShape(
            pb.GEOM_BOX,
            halfExtents=list(map(float, half_extents_m)),
            rgbaColor=list(rgba),
            physicsClientId=self.client,
        )
        return self._body(vs, T_world_obj)

    def add_textured_quad(
        self,
        texture_rgb: np.ndarray,
        size_m: tuple[float, float],
        T_world_obj: np.ndarray,
        grid: tuple[int, int] = (1, 1),
        double_sided: bool = True,
    ) -> int:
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
            raise ValueError(
                f"texture must be (H, W, 3) uint8, got {texture_rgb.shape} {texture_rgb.dtype}"
            )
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
        vs = pb.createVisualShape(
            pb.GEOM_MESH,
            vertices=verts,
            indices=idx,
            uvs=uvs,
            normals=normals,
            physicsClientId=self.client,
        )
        body = self._body(vs, T_world_obj)
        self._n_textures += 1
        path = self._tmp / f"tex{self._n_textures}.png"
        cv2.imwrite(str(path), cv2.cvtColor(texture_rgb, cv2.COLOR_RGB2BGR))
        tex = pb.loadTexture(str(path), physicsClientId=self.client)
        pb.changeVisualShape(
            body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=self.client
        )
        return body

    def set_pose(self, body: int, T_world_obj: np.ndarray) -> None:
        pos, quat = _pose_to_pybullet(T_world_obj)
        pb.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=self.client)

    def remove(self, body: int) -> None:
        pb.removeBody(body, physicsClientId=self.client)

    def add_cullable(self, body: int, link: int, box_local: np.ndarray) -> None:
        """Let renders skip the visual shape of ``(body, link)`` when it is off their canvas.

        box_local : (8, 3) corners of a box that holds the link's visual geometry, in the
        link's frame (the URDF link frame; the base's for ``link = -1``). The TinyRenderer
        transforms every triangle of the scene on every call, wherever its canvas looks, so a
        small window of a detailed robot costs nearly a full image; a render now hides (alpha
        0, which the TinyRenderer skips) each such shape whose box projects wholly outside its
        canvas and restores it afterwards: the image is the same, as the shape had no pixel
        there. The link must have exactly one visual shape (its colour is restored as read).
        """
        shapes = [
            v for v in pb.getVisualShapeData(body, physicsClientId=self.client) if v[1] == link
        ]
        if len(shapes) != 1:
            raise ValueError(
                f"body {body} link {link} has {len(shapes)} visual shapes; only a "
                "link with exactly one can be culled"
            )
        box = np.asarray(box_local, dtype=float)
        if box.shape != (8, 3) or not np.isfinite(box).all():
            raise ValueError(f"box_local must be (8, 3) finite corners, got {box.shape}")
        self._cullable.append((int(body), int(link), box, [float(c) for c in shapes[0][7]]))

    def _link_poses(self, body: int, links: list[int]) -> np.ndarray:
        """(n, 4, 4) world poses of the URDF frames of ``links`` of ``body`` (-1: the base)."""
        from scipy.spatial.transform import Rotation

        c = self.client
        pos, quat = np.zeros((len(links), 3)), np.zeros((len(links), 4))
        j = [k for k in links if k >= 0]
        if j:  # one call for all: the URDF link frames (not the inertial frames)
            st = pb.getLinkStates(body, j, computeForwardKinematics=True, physicsClientId=c)
            it = iter(st)
            for i, k in enumerate(links):
                if k >= 0:
                    s_ = next(it)
                    pos[i], quat[i] = s_[4], s_[5]
        if -1 in links:  # the base pose pybullet reports is its inertial frame's
            p_wi, q_wi = pb.getBasePositionAndOrientation(body, physicsClientId=c)
            p_li, q_li = pb.getDynamicsInfo(body, -1, physicsClientId=c)[3:5]
            i = links.index(-1)
            pos[i], quat[i] = pb.multiplyTransforms(p_wi, q_wi, *pb.invertTransform(p_li, q_li))
        T = np.tile(np.eye(4), (len(links), 1, 1))
        T[:, :3, :3] = Rotation.from_quat(quat).as_matrix()
        T[:, :3, 3] = pos
        return T

    def _hide_outside(self, camera: Camera, near: float, margin_px: float = 2.0) -> list:
        """Hide the cullable shapes whose box projects outside ``camera``'s (pinhole) canvas;
        returns what :meth:`_restore` needs. A box reaching behind the near plane is kept."""
        if not self._cullable:
            return []
        T = np.concatenate(
            [
                self._link_poses(b, [k for b2, k, _, _ in self._cullable if b2 == b])
                for b in dict.fromkeys(b for b, _, _, _ in self._cullable)
            ]
        )
        order = [
            i
            for b in dict.fromkeys(b for b, _, _, _ in self._cullable)
            for i, c in enumerate(self._cullable)
            if c[0] == b
        ]
        boxes = np.stack([self._cullable[i][2] for i in order])  # (n, 8, 3)
        T_cam = camera.T_cam_world @ T  # (n, 4, 4)
        P = np.einsum("nij,nkj->nki", T_cam[:, :3, :3], boxes) + T_cam[:, None, :3, 3]
        z = P[..., 2]
        front = (z > near).all(1)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = camera.fx * P[..., 0] / z + camera.cx
            v = camera.fy * P[..., 1] / z + camera.cy
        W, H = camera.width, camera.height
        out = front & (
            (u.max(1) < -margin_px)
            | (u.min(1) > W - 1 + margin_px)
            | (v.max(1) < -margin_px)
            | (v.min(1) > H - 1 + margin_px)
        )
        hidden = []
        for i in np.flatnonzero(out):
            body, link, _, rgba = self._cullable[order[i]]
            pb.changeVisualShape(
                body, link, rgbaColor=rgba[:3] + [0.0], physicsClientId=self.client
            )
            hidden.append((body, link, rgba))
        return hidden

    def _restore(self, hidden: list) -> None:
        for body, link, rgba in hidden:
            pb.changeVisualShape(body, link, rgbaColor=rgba, physicsClientId=self.client)

    def _body(self, visual_shape: int, T_world_obj: np.ndarray) -> int:
        if visual_shape < 0:
            raise RuntimeError("pybullet could not create the visual shape")
        pos, quat = _pose_to_pybullet(T_world_obj)
        return pb.createMultiBody(
            baseMass=0,
            baseVisualShapeIndex=visual_shape,
            basePosition=pos,
            baseOrientation=quat,
            physicsClientId=self.client,
        )

    # ------------------------------------------------------------------ rendering
    def render_pinhole(
        self, camera: Camera, near: float = 0.02, far: float = 10.0, light: Light | None = None
    ) -> Frame:
        """Render through the pinhole part of ``camera`` (its distortion is ignored)."""
        light = light or Light()
        W, H = camera.width, camera.height
        # a culled shape would still cast its shadow into the canvas: no culling with shadows
        hidden = [] if light.shadow else self._hide_outside(camera, near)
        try:
            _, _, rgba, depth_buf, seg = pb.getCameraImage(
                W,
                H,
                camera.pybullet_view_matrix(),
                camera.pybullet_projection_matrix(near, far),
                lightDirection=list(light.direction),
                lightColor=list(light.color),
                lightAmbientCoeff=light.ambient,
                lightDiffuseCoeff=light.diffuse,
                lightSpecularCoeff=light.specular,
                shadow=int(light.shadow),
                renderer=pb.ER_TINY_RENDERER,
                physicsClientId=self.client,
            )
        finally:
            self._restore(hidden)
        seg = np.asarray(seg, dtype=np.int32).reshape(H, W)
        bg = seg < 0
        # the background colour goes in as one 32-bit RGBA word per pixel (a masked write of
        # three channels took four times as long)
        rgba = np.array(rgba, dtype=np.uint8).reshape(H, W, 4)
        word = np.array([*self.background_rgb, 255], np.uint8).view(np.uint32)[0]
        np.putmask(rgba.view(np.uint32).reshape(H, W), bg, word)
        rgb = cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB)
        depth = depth_from_pybullet_buffer(np.asarray(depth_buf).reshape(H, W), near, far)
        np.putmask(depth, bg, far)
        seg[bg] = -1
        return Frame(rgb=rgb, depth=depth.astype(np.float32), seg=seg)

    def render(
        self,
        camera: Camera,
        supersample: int = 1,
        near: float = 0.02,
        far: float = 10.0,
        light: Light | None = None,
    ) -> Frame:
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
        rgb_hi = cv2.remap(
            frame.rgb,
            *maps_hi,
            interpolation=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=self.background_rgb,
        )
        rgb = (
            rgb_hi
            if s == 1
            else cv2.resize(rgb_hi, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
        )
        depth = cv2.remap(
            frame.depth,
            *maps_lo,
            interpolation=cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=far,
        )
        seg = cv2.remap(
            frame.seg.astype(np.float32),
            *maps_lo,
            interpolation=cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=-1,
        ).astype(np.int32)
        return Frame(rgb=rgb, depth=depth, seg=seg)

    def render_window(
        self,
        camera: Camera,
        window: tuple[int, int, int, int],
        supersample: int = 3,
        near: float = 0.02,
        far: float = 10.0,
        light: Light | None = None,
    ) -> np.ndarray:
        """RGB of the window ``(x0, y0, w, h)`` of :meth:`render`'s image, (h, w, 3) uint8.

        The same samples as the full render (the full image's remap tables, sliced), but
        pybullet rasterises only the part of the pinhole canvas the window needs: a cheap way
        to supersample a small region, e.g. around a marker.
        """
        return self.render_canvas(camera, window, supersample, near, far, light).rgb(window)

    def render_window_frame(
        self,
        camera: Camera,
        window: tuple[int, int, int, int],
        near: float = 0.02,
        far: float = 10.0,
        light: Light | None = None,
    ) -> Frame:
        """The window ``(x0, y0, w, h)`` of :meth:`render`'s 1x frame (colour, depth and
        segmentation sampled as the full render samples them)."""
        return self.render_canvas(camera, window, 1, near, far, light).frame(window)[0]

    def render_canvas(
        self,
        camera: Camera,
        window: tuple[int, int, int, int],
        supersample: int = 1,
        near: float = 0.02,
        far: float = 10.0,
        light: Light | None = None,
    ) -> Canvas:
        """Rasterise the part of :meth:`render`'s pinhole canvas at ``supersample`` x that the
        window ``(x0, y0, w, h)`` needs, both at that factor and at 1x (an odd factor's
        canvas holds the 1x canvas' samples: every ``supersample``-th row and column); see
        :class:`Canvas` for what it gives."""
        s = int(supersample)
        if s < 1 or s % 2 == 0:
            raise ValueError(f"supersample must be an odd integer >= 1, got {supersample}")
        sub, origin = self._window_canvas(camera, window, s)
        return Canvas(
            camera, s, origin, self.render_pinhole(sub, near, far, light), self.background_rgb, far
        )

    def _window_canvas(self, camera: Camera, window, s: int) -> tuple[Camera, tuple[int, int]]:
        """The crop of the s x pinhole canvas a window render rasterises, and its origin."""
        pin, mx, my, nx, ny = _window_maps(camera, window, s)
        pin1, mx1, my1, nx1, ny1 = _window_maps(camera, window, 1)
        d = _canvas_offset(pin1, pin, s)
        # the s x samples with a margin, and every 1x sample that the 1x maps interpolate
        lo_x = min(
            int(np.floor(mx.min())) - 2,
            s * (int(np.floor(min(mx1.min(), nx1.min()))) + d[0]) + s // 2,
        )
        lo_y = min(
            int(np.floor(my.min())) - 2,
            s * (int(np.floor(min(my1.min(), ny1.min()))) + d[1]) + s // 2,
        )
        hi_x = max(
            int(np.ceil(mx.max())) + 2,
            s * (int(np.ceil(max(mx1.max(), nx1.max()))) + 1 + d[0]) + s // 2,
        )
        hi_y = max(
            int(np.ceil(my.max())) + 2,
            s * (int(np.ceil(max(my1.max(), ny1.max()))) + 1 + d[1]) + s // 2,
        )
        bx0, by0 = max(lo_x, 0), max(lo_y, 0)
        bx1, by1 = min(hi_x, pin.width - 1), min(hi_y, pin.height - 1)
        sub = pin.crop(bx0, by0, bx1 - bx0 + 1, by1 - by0 + 1).copy(T_cam_world=camera.T_cam_world)
        return sub, (bx0, by0)

    def render_over(
        self,
        camera: Camera,
        base: Frame,
        windows,
        bodies,
        supersample: int = 1,
        near: float = 0.02,
        far: float = 10.0,
        light: Light | None = None,
        grow_px: int = 8,
    ) -> tuple[Frame, list[Canvas]]:
        """The 1x frame :meth:`render` would give now, from ``base`` and a few window renders;
        and those renders (:class:`Canvas`, at ``supersample`` x, for other windows they hold).

        base : this scene's 1x frame through ``camera`` rendered without ``bodies`` (pybullet
            body ids, e.g. marker quads moved out of view), everything else as now.
        windows : ``(x0, y0, w, h)`` image windows that together hold every pixel the
            ``bodies`` can reach (e.g. the bounding boxes of their projections, padded).

        A pixel takes the window render's colour where one of the pinhole samples it
        interpolates shows one of ``bodies``, and the window's depth and segmentation where
        its nearest sample does; everywhere else the full render would draw exactly ``base``
        (the TinyRenderer draws each pixel's nearest triangle, and these bodies are not
        nearest there), so ``base`` is kept. A window whose reached pixels touch its inner edge
        where no other window lies beyond was too small for what it holds: it grows by
        ``grow_px`` and is rendered again. With shadows (bodies shade others) this falls back
        to a full render (and no canvas).
        """
        light = light or Light()
        if light.shadow:
            return self.render(camera, 1, near, far, light), []
        bodies = np.asarray(sorted(set(int(b) for b in bodies)), dtype=np.int32)
        W, H = camera.width, camera.height
        if base.rgb.shape != (H, W, 3) or base.seg.shape != (H, W):
            raise ValueError(f"base frame is {base.rgb.shape[1::-1]}, the camera {W}x{H}")
        rgb, depth, seg = base.rgb.copy(), base.depth.copy(), base.seg.copy()
        windows = [tuple(int(v) for v in win) for win in windows]
        covered = np.zeros((H, W), bool)  # by some window: another window's body may cross in
        for x0, y0, w, h in windows:
            covered[y0 : y0 + h, x0 : x0 + w] = True
        canvases = []
        for x0, y0, w, h in windows:
            while True:
                cv = self.render_canvas(camera, (x0, y0, w, h), supersample, near, far, light)
                fr, reach = cv.frame((x0, y0, w, h), bodies)
                near_hit = np.isin(fr.seg, bodies)
                hit = reach | near_hit
                xs = slice(x0, x0 + w)
                ys = slice(y0, y0 + h)
                edge = (
                    (y0 > 0 and (hit[0] & ~covered[y0 - 1, xs]).any())
                    or (y0 + h < H and (hit[-1] & ~covered[y0 + h, xs]).any())
                    or (x0 > 0 and (hit[:, 0] & ~covered[ys, x0 - 1]).any())
                    or (x0 + w < W and (hit[:, -1] & ~covered[ys, x0 + w]).any())
                )
                if not edge:
                    break
                x1, y1 = min(x0 + w + grow_px, W), min(y0 + h + grow_px, H)
                x0, y0 = max(x0 - grow_px, 0), max(y0 - grow_px, 0)
                w, h = x1 - x0, y1 - y0
                covered[y0:y1, x0:x1] = True
            canvases.append(cv)
            sl = (slice(y0, y0 + h), slice(x0, x0 + w))
            rgb[sl][reach] = fr.rgb[reach]
            depth[sl][near_hit] = fr.depth[near_hit]
            seg[sl][near_hit] = fr.seg[near_hit]
        return Frame(rgb=rgb, depth=depth, seg=seg), canvases


def _pose_to_pybullet(T_world_obj: np.ndarray) -> tuple[list[float], list[float]]:
    from scipy.spatial.transform import Rotation

    T = np.asarray(T_world_obj, dtype=float)
    q = Rotation.from_matrix(T[:3, :3]).as_quat()  # (x, y, z, w), pybullet's order
    return T[:3, 3].tolist(), q.tolist()
