"""Robots with markers: the boxes that bound a URDF's visuals, and :class:`PairRenderer`, the
robot rendered with its markers and without."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet as pb

from .. import geometry as geo
from ..camera import Camera
from .frame import Frame, Light
from .maps import Canvas
from .scene import Scene


def urdf_visual_boxes(urdf: str | Path) -> dict[str, np.ndarray | None]:
    """Per link of a URDF, the (8, 3) corners of a box (in the link frame) that holds all its
    visual geometry; ``None`` for a link with a visual this cannot bound (a mesh that is not
    an OBJ file); links without visuals are left out.

    Meshes are bounded by their vertices (OBJ ``v`` lines, times the mesh scale), primitives by
    their extents, each placed by its visual origin; the box is the axis-aligned one of all
    those corners. Hand-written: it reads only the few URDF elements pybullet renders, and a
    URDF library would be a dependency for that alone.
    """
    from ..robots import _pose  # URDF's fixed-axis roll-pitch-yaw

    urdf = Path(urdf)
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as e:
        raise ValueError(f"cannot read URDF {urdf}: {e}") from e

    def floats(el, attr: str, default: str) -> np.ndarray:
        return np.array(
            [float(v) for v in (el.get(attr, default) if el is not None else default).split()]
        )

    out: dict[str, np.ndarray | None] = {}
    for link in root.findall("link"):
        pts, ok = [], True
        for vis in link.findall("visual"):
            o = vis.find("origin")
            T = _pose(floats(o, "xyz", "0 0 0"), floats(o, "rpy", "0 0 0"))
            g = vis.find("geometry")
            lo = hi = None
            if g is not None and g.find("mesh") is not None:
                m = g.find("mesh")
                fn = m.get("filename", "")
                path = Path(fn[len("package://") :] if fn.startswith("package://") else fn)
                path = path if path.is_absolute() else urdf.parent / path
                if path.suffix.lower() != ".obj" or not path.exists():
                    ok = False
                    break
                V = np.array(
                    [
                        ln.split()[1:4]
                        for ln in path.read_text(errors="replace").splitlines()
                        if ln.startswith("v ")
                    ],
                    dtype=float,
                )
                if not len(V):
                    continue
                V = V * floats(m, "scale", "1 1 1")
                lo, hi = V.min(0), V.max(0)
            elif g is not None and g.find("box") is not None:
                hi = floats(g.find("box"), "size", "0 0 0") / 2
                lo = -hi
            elif g is not None and g.find("sphere") is not None:
                r = float(g.find("sphere").get("radius", 0))
                lo, hi = -np.full(3, r), np.full(3, r)
            elif g is not None and (
                g.find("cylinder") is not None or g.find("capsule") is not None
            ):
                c = g.find("cylinder") if g.find("cylinder") is not None else g.find("capsule")
                r, L = float(c.get("radius", 0)), float(c.get("length", 0))
                hz = L / 2 + (r if c.tag == "capsule" else 0.0)
                lo, hi = np.array([-r, -r, -hz]), np.array([r, r, hz])
            else:
                ok = False
                break
            corners = np.array(
                [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
            pts.append(geo.transform_points(T, corners))
        if not ok:
            out[link.get("name")] = None
        elif pts:
            P = np.concatenate(pts)
            lo, hi = P.min(0), P.max(0)
            out[link.get("name")] = np.array(
                [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
    return out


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
        from .. import markers as mk
        from ..robots import PybulletRobot

        self.scene = Scene(background_rgb)
        self.spec = spec
        self.robot = PybulletRobot(spec, self.scene.client)
        self.marker_bodies: list[int] = []
        self._T_centre_quad = []
        self._quad_side = []
        self._T_world_markers: np.ndarray | None = None
        for m in spec.markers:
            tex = mk.texture(m.aruco_id, spec.aruco_dict, m.border_cells, cell_px)
            side = mk.quad_side(m.side_m, spec.aruco_dict, m.border_cells)
            cells = tex.shape[0] // cell_px
            body = self.scene.add_textured_quad(tex, (side, side), _HIDDEN, grid=(cells, cells))
            T = np.eye(4)
            T[:2, 3] = -side / 2  # the quad's origin is its corner; the marker frame its centre
            self.marker_bodies.append(body)
            self._T_centre_quad.append(T)
            self._quad_side.append(side)
        # window renders skip the links they cannot see (the Panda's meshes hold ~120k
        # triangles, which the TinyRenderer transforms on every call); a link with several
        # visuals (their colours cannot be restored one by one) is always drawn
        n_vis: dict[int, int] = {}
        for v in pb.getVisualShapeData(self.robot.body, physicsClientId=self.scene.client):
            n_vis[v[1]] = n_vis.get(v[1], 0) + 1
        for name, box in urdf_visual_boxes(spec.urdf).items():
            j = self.robot.link_index.get(name)
            if box is not None and j is not None and n_vis.get(j) == 1:
                self.scene.add_cullable(self.robot.body, j, box)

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
        self._T_world_markers = None if T_world_markers is None else np.asarray(T_world_markers)

    def marker_windows(
        self, camera: Camera, pad_px: int = 3, pad_side: float = 0.0
    ) -> dict[int, tuple]:
        """``{k: (x0, y0, w, h)}``: the image window of each shown marker quad (its projected
        corners' bounding box, quiet zone included, grown by ``pad_px``), grown to hold the
        black square's corners grown by ``pad_side`` times its mean projected side plus
        ``pad_px`` (the label windows of the dataset); the whole image for a quad reaching
        behind the camera. Empty while the markers are hidden."""
        if self._T_world_markers is None:
            return {}
        W, H = camera.width, camera.height
        out = {}
        for k, T in enumerate(self._T_world_markers):
            a = self._quad_side[k]
            quad = np.array([[0, 0, 0], [a, 0, 0], [a, a, 0], [0, a, 0]], dtype=float)
            uv = camera.project(geo.transform_points(T @ self._T_centre_quad[k], quad))
            h_ = self.spec.markers[k].side_m / 2
            sq = camera.project(
                geo.transform_points(
                    T, np.array([[-h_, -h_, 0], [h_, -h_, 0], [h_, h_, 0], [-h_, h_, 0]])
                )
            )
            if not (np.isfinite(uv).all() and np.isfinite(sq).all()):
                out[k] = (0, 0, W, H)
                continue
            side = float(np.linalg.norm(sq - np.roll(sq, 1, axis=0), axis=1).mean())
            g = pad_side * side
            x0, y0 = np.floor(np.minimum(uv.min(0), sq.min(0) - g)).astype(int) - pad_px
            x1, y1 = np.ceil(np.maximum(uv.max(0), sq.max(0) + g)).astype(int) + pad_px
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, W - 1), min(y1, H - 1)
            # a quad projected beyond the image is left to render_over's growing windows from
            # the nearest image edge
            x0, y0 = min(x0, W - 1), min(y0, H - 1)
            x1, y1 = max(x1, x0), max(y1, y0)
            out[k] = (int(x0), int(y0), int(x1 - x0 + 1), int(y1 - y0 + 1))
        return out

    def render(
        self,
        camera: Camera,
        light: Light | None = None,
        supersample: int = 1,
        background_rgb: tuple[int, int, int] | None = None,
    ) -> Frame:
        """Render the scene as it is posed now (see :meth:`pose`)."""
        if background_rgb is not None:
            self.scene.background_rgb = tuple(int(c) for c in background_rgb)
        return self.scene.render(camera, supersample=supersample, light=light)

    def render_window(
        self, camera: Camera, window, supersample: int = 3, light: Light | None = None
    ) -> np.ndarray:
        """RGB of a window of the image as posed now; see :meth:`Scene.render_window`."""
        return self.scene.render_window(camera, window, supersample, light=light)

    def render_over(
        self,
        camera: Camera,
        clean: Frame,
        windows,
        light: Light | None = None,
        supersample: int = 1,
    ) -> tuple[Frame, list[Canvas]]:
        """The 1x frame with the markers as shown now, from ``clean`` (the same pose rendered
        with the markers hidden, same light and background) and window renders around the
        markers (e.g. :meth:`marker_windows`), and those renders at ``supersample`` x; see
        :meth:`Scene.render_over`."""
        return self.scene.render_over(
            camera, clean, windows, self.marker_bodies, supersample, light=light
        )
