"""The pybullet scene and rendering through a :class:`~kpwork.camera.Camera`.

pybullet runs in DIRECT mode with its CPU TinyRenderer. OpenGL projections cannot express lens
distortion, so a distorted image is made the way a lens makes it: a pinhole image of a wider
field is rendered (optionally supersampled for anti-aliasing) and resampled at the undistorted
position of every output pixel with ``cv2.remap``. Depth is camera-frame Z in metres (the same
in the pinhole and the distorted image); segmentation holds pybullet body ids (-1 background).

The package's modules: ``frame`` (:class:`Frame`, :class:`Light`), ``scene``
(:class:`Scene`), ``maps`` (lens remap tables, window canvases) and ``pairs`` (URDF visual
boxes, :class:`PairRenderer`) and ``clutter`` (:class:`Clutter`: backdrop, floor and objects
kept off the robot; the defocus); every name is imported from here.
"""

from .clutter import (
    OBJECTS,
    Clutter,
    blur_radius,
    defocus,
    procedural_texture,
    robot_extent,
)
from .frame import (
    Frame,
    Light,
)
from .maps import (
    Canvas,
    nearest_remap,
)
from .pairs import (
    PairRenderer,
    urdf_visual_boxes,
)
from .scene import (
    Scene,
)

__all__ = [
    "OBJECTS",
    "Clutter",
    "blur_radius",
    "defocus",
    "procedural_texture",
    "robot_extent",
    "Canvas",
    "Frame",
    "Light",
    "nearest_remap",
    "PairRenderer",
    "Scene",
    "urdf_visual_boxes",
]
