"""What a render returns (:class:`Frame`) and how it is lit (:class:`Light`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
