"""The detector's configuration and its three nets: the coarse heatmap net, the refine net and
hole mode's context net."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from .. import torchkit as knn


class DetectorError(ValueError):
    """Bad input to the detector (image size, missing checkpoint, empty training set)."""


@dataclass(frozen=True)
class DetectorConfig:
    n_keypoints: int = 4
    image_hw: tuple = (480, 640)
    coarse_scale: float = 0.25
    coarse_width: int = 24
    refine_width: int = 16
    crop_px: int = 48
    sigma_coarse: float = 1.0  # heatmap target sigma, in coarse output cells
    sigma_refine: float = 1.5  # ... in refine cells (pixels at refine_scale 1)
    # context refinement ("hole" mode): the refine net sees its crop with a disc blanked out
    # around every keypoint estimate, large enough to hide the marker's footprint (the
    # inpainting mask) wherever the true point lies within rho of the estimate. Outside the
    # footprint a marker image, an inpainted one and a clean one are the same pixels, so the
    # net can only learn the robot around the point, never the marker or its inpainted fill.
    hole: bool = False
    hole_radius_px: tuple = ()  # per keypoint: the largest footprint half-extent in training
    hole_rho_px: tuple = (24.0, 8.0, 3.0)  # assumed estimate error per refinement pass
    refine_scale: float = 1.0  # the refine crop is resized by this before the net
    refine_head: str = "heatmap"  # hole mode: "heatmap" or "regress" (offset from the centre)
    # hole mode's optional wide stage between the coarse net and the refinement: a regression
    # net on a large, downscaled hole crop that pulls the coarse estimate into the
    # refinement's reach (the coarse net, trained on marked images, is biased on clean ones)
    wide_crop_px: int = 0  # 0: no wide stage
    wide_scale: float = 0.25
    wide_rho_px: tuple = ()
    # stride-2 kernel of the coarse and refine nets, whose pyramids upsample (see
    # kpwork.torchkit.down_conv): 4 keeps each level's features where the finer levels see them;
    # 3, the checkpoints before 2026-12-17, displaced the coarse net's 1/16 level by 7 of
    # its input pixels against its 1/2 level. The context nets only flatten: they keep 3.
    down_kernel: int = 4


def _block(i: int, o: int, s: int = 1, down_kernel: int = 3) -> nn.Sequential:
    conv = (
        nn.Conv2d(i, o, 3, 1, 1, bias=False)
        if s == 1
        else knn.down_conv(i, o, down_kernel, bias=False)
    )
    return nn.Sequential(conv, nn.BatchNorm2d(o), nn.ReLU(inplace=True))


class CoarseNet(nn.Module):
    """(B, 3, h, w) -> (B, K, h/2, w/2) heatmap logits; h, w multiples of 16."""

    def __init__(self, k: int, c: int = 24, down_kernel: int = 4) -> None:
        super().__init__()
        dk = down_kernel
        self.s1 = nn.Sequential(_block(3, c, 2, dk), _block(c, c))  # h/2
        self.s2 = nn.Sequential(_block(c, 2 * c, 2, dk), _block(2 * c, 2 * c))  # h/4
        self.s3 = nn.Sequential(_block(2 * c, 4 * c, 2, dk), _block(4 * c, 4 * c))  # h/8
        self.s4 = nn.Sequential(
            _block(4 * c, 4 * c, 2, dk), _block(4 * c, 4 * c), _block(4 * c, 4 * c)
        )  # h/16: context for keypoint identity
        # feature-pyramid laterals to c channels, fused at h/2
        self.l4, self.l3 = nn.Conv2d(4 * c, c, 1), nn.Conv2d(4 * c, c, 1)
        self.l2, self.l1 = nn.Conv2d(2 * c, c, 1), nn.Conv2d(c, c, 1)
        self.fuse = _block(c, c)
        self.head = nn.Conv2d(c, k, 1)
        nn.init.constant_(self.head.bias, -4.0)  # start near "no keypoint anywhere"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = self.s1(x)
        b = self.s2(a)
        c = self.s3(b)
        d = self.s4(c)
        up = F.interpolate
        z = self.l3(c) + up(self.l4(d), size=c.shape[-2:], mode="bilinear")
        z = self.l2(b) + up(z, size=b.shape[-2:], mode="bilinear")
        z = self.l1(a) + up(z, size=a.shape[-2:], mode="bilinear")  # (B, c, h/2, w/2)
        return self.head(self.fuse(z))


class RefineNet(nn.Module):
    """(B, C, S, S) crops -> (B, K, S, S) heatmap logits; S multiple of 8. C is 3 (RGB) or 4
    (RGB with holes, and the hole mask)."""

    def __init__(self, k: int, c: int = 16, in_ch: int = 3, down_kernel: int = 4) -> None:
        super().__init__()
        dk = down_kernel
        self.e0 = nn.Sequential(_block(in_ch, c), _block(c, c))
        self.e1 = nn.Sequential(_block(c, 2 * c, 2, dk), _block(2 * c, 2 * c))
        self.e2 = nn.Sequential(_block(2 * c, 4 * c, 2, dk), _block(4 * c, 4 * c))
        self.e3 = nn.Sequential(_block(4 * c, 4 * c, 2, dk), _block(4 * c, 4 * c))
        self.d2 = _block(8 * c, 2 * c)
        self.d1 = _block(4 * c, c)
        self.d0 = _block(2 * c, c)
        self.head = nn.Conv2d(c, k, 1)
        nn.init.constant_(self.head.bias, -4.0)  # as the coarse head: start near "nowhere"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        up = F.interpolate
        a = self.e0(x)
        b = self.e1(a)
        c = self.e2(b)
        d = self.e3(c)
        z = self.d2(torch.cat([c, up(d, size=c.shape[-2:], mode="bilinear")], 1))
        z = self.d1(torch.cat([b, up(z, size=b.shape[-2:], mode="bilinear")], 1))
        z = self.d0(torch.cat([a, up(z, size=a.shape[-2:], mode="bilinear")], 1))
        return self.head(z)


class ContextNet(nn.Module):
    """(B, 4, S, S) hole crops -> (B, K, 2) offset (x, y) of each keypoint from the crop's
    centre, in cells. A heatmap must put its peak inside the blank disc, far from any
    feature; a regression from the flattened context map reads the geometry around the disc
    as a whole. S a multiple of 32."""

    def __init__(self, k: int, c: int = 16, size: int = 96) -> None:
        super().__init__()
        self.k = k
        self.enc = nn.Sequential(
            _block(4, c),
            _block(c, c, 2),
            _block(c, 2 * c),
            _block(2 * c, 2 * c, 2),
            _block(2 * c, 4 * c),
            _block(4 * c, 4 * c, 2),
            _block(4 * c, 4 * c),
            _block(4 * c, 4 * c, 2),
            _block(4 * c, 4 * c, 2),
        )
        n = 4 * c * (size // 32) ** 2
        self.fc = nn.Sequential(
            nn.Flatten(), nn.Linear(n, 256), nn.ReLU(inplace=True), nn.Linear(256, 2 * k)
        )
        nn.init.zeros_(self.fc[-1].weight)
        nn.init.zeros_(self.fc[-1].bias)  # start at "the estimate is right"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.enc(x)).reshape(-1, self.k, 2)  # -1: traceable at any batch
