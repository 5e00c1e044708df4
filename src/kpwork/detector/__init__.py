"""Keypoint detector: a two-stage heatmap network in plain torch, sized for a CPU.

Stage 1 (``CoarseNet``) sees the whole image at ``coarse_scale`` (1/4 by default) and puts
one heatmap per keypoint at stride 2 of its input: it finds *where* each keypoint is, within a
few pixels, and whether it is there (the heatmap's peak is the score). Stage 2 (``RefineNet``)
sees a ``crop_px`` window of the full-resolution image around each coarse estimate and puts a
full-resolution heatmap per keypoint; the coordinate is the soft-argmax of that keypoint's
heatmap in a window around its peak (integral regression, trained with an L1 loss on the
coordinate), so the estimate is sub-pixel. Both stages are small fully convolutional nets (no
pretrained weights exist here): the cost follows the number of keypoints, not the image size.

Coordinates everywhere are pixels of the original image, (0, 0) the centre of the top-left
pixel.

The package's modules, one per section: ``nets`` (config and nets), ``coords`` (cells,
decoders, targets, loss), ``augmentation`` (augmentation and context crops), ``model``
(:class:`Detector`, pass schedules) and ``training``; every name is imported from here.
"""

from .augmentation import (
    add_distractors,
    augment,
    hole_crop,
    jitter_fill,
)
from .coords import (
    _gaussians,
    coarse_cell_to_px,
    focal_loss,
    local_peak,
    local_soft_argmax,
    peak_centroid,
    px_to_coarse_cell,
    soft_argmax,
)
from .model import (
    PASSES,
    Detector,
    apply_passes,
    coarse_only_trained,
    load_with_passes,
)
from .nets import (
    CoarseNet,
    ContextNet,
    DetectorConfig,
    DetectorError,
    RefineNet,
)
from .training import (
    TrainConfig,
    load_trained,
    train,
    training_fingerprint,
)

__all__ = [
    "_gaussians",
    "add_distractors",
    "apply_passes",
    "coarse_only_trained",
    "augment",
    "coarse_cell_to_px",
    "CoarseNet",
    "ContextNet",
    "Detector",
    "DetectorConfig",
    "DetectorError",
    "focal_loss",
    "hole_crop",
    "jitter_fill",
    "load_trained",
    "load_with_passes",
    "local_peak",
    "local_soft_argmax",
    "PASSES",
    "peak_centroid",
    "px_to_coarse_cell",
    "RefineNet",
    "soft_argmax",
    "train",
    "TrainConfig",
    "training_fingerprint",
]
