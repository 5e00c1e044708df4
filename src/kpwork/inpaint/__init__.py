"""Inpainting the markers away: OpenCV baselines and a small learned inpainter (LaMa-like).

One interface for every method: ``inpaint(image, mask, method, model)`` returns an image of the
same size where only the masked pixels may change.

The learned inpainter follows LaMa's idea (fast Fourier convolutions give every layer an
image-wide receptive field) at a size a 2-core CPU trains in minutes: it works on crops around
each masked region and pastes the result back, so its cost scales with the masks, not the
image. No pretrained weights exist here, so it is trained from scratch on the workbook's own
marker-free renders, which is what seed 000 did to adapt big-lama to its robot.

The package's modules, one per section: ``classical`` (the interface and OpenCV's methods),
``quality`` (scores of a fill), ``net`` (the network), ``learned`` (:class:`LearnedInpainter`),
``training`` and ``placement`` (marker-shaped masks on marker-free images, the training data
of the inpainter that sees no clean render of a labelled configuration); every name is
imported from here.
"""

from .classical import (
    METHODS,
    WINDOWS_VERSION,
    InpaintError,
    check_inputs,
    inpaint,
)
from .learned import (
    LearnedInpainter,
    crop_windows,
    downscale_map,
    downscale_masked,
)
from .net import (
    EXEMPLAR_CHANNELS,
    FFC,
    FFCResBlock,
    FourierUnit,
    InpaintNet,
    NetConfig,
    exemplar_map,
)
from .placement import (
    PLACEMENTS,
    MaskPlacer,
    foreground,
    jitter_blob,
    mask_blobs,
    placed_patches,
    stamp,
)
from .quality import (
    area_downscale,
    fill_offset,
    fill_window,
    region_metrics,
)
from .training import (
    TrainConfig,
    extract_patches,
    gaussian_blur,
    load_trained,
    low_pass_l1,
    random_mask,
    train,
)

__all__ = [
    "area_downscale",
    "check_inputs",
    "crop_windows",
    "downscale_map",
    "downscale_masked",
    "EXEMPLAR_CHANNELS",
    "exemplar_map",
    "extract_patches",
    "FFC",
    "FFCResBlock",
    "fill_offset",
    "fill_window",
    "foreground",
    "FourierUnit",
    "gaussian_blur",
    "inpaint",
    "jitter_blob",
    "InpaintError",
    "InpaintNet",
    "LearnedInpainter",
    "load_trained",
    "low_pass_l1",
    "mask_blobs",
    "MaskPlacer",
    "METHODS",
    "NetConfig",
    "placed_patches",
    "PLACEMENTS",
    "random_mask",
    "region_metrics",
    "stamp",
    "train",
    "TrainConfig",
    "WINDOWS_VERSION",
]
