"""The learned inpainter's network: fast Fourier convolutions (LaMa's), its configuration, and
the exemplar map it reads beside the mask."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from .. import torchkit as knn
from .classical import InpaintError

# ---------------------------------------------------------------------- the network
EXEMPLAR_CHANNELS = 4  # an exemplar map's RGB - 0.5 and its presence (NetConfig.exemplar)


def exemplar_map(fill: np.ndarray, covered: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 4) float32 map of an exemplar fill (:meth:`kpwork.exemplar.ExemplarBank.fill`,
    (H, W, 3) uint8) for a net with ``NetConfig.exemplar``: RGB / 255 - 0.5 and 1, or 0
    wherever ``covered`` (H, W) bool is False (a masked pixel no exemplar filled); the net
    reads it inside the mask only."""
    fill = np.asarray(fill)
    if fill.ndim != 3 or fill.shape[2] != 3:
        raise InpaintError(f"an exemplar fill is (H, W, 3), got {fill.shape}")
    out = np.ones((*fill.shape[:2], EXEMPLAR_CHANNELS), np.float32)
    out[..., :3] = fill.astype(np.float32) / 255.0 - 0.5
    if covered is not None:
        out[~np.asarray(covered, bool)] = 0.0
    return out


class FourierUnit(nn.Module):
    """Pointwise convolution in the frequency domain: every output pixel sees the whole crop."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(2 * c, 2 * c, 1, bias=False)
        self.bn = nn.BatchNorm2d(2 * c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, H, W = x.shape
        f = torch.fft.rfft2(x, norm="ortho")  # (B, C, H, W//2+1) complex
        f = torch.cat([f.real, f.imag], dim=1)  # (B, 2C, H, W//2+1)
        f = F.gelu(self.bn(self.conv(f)))
        re, im = f.chunk(2, dim=1)
        return torch.fft.irfft2(torch.complex(re, im), s=(H, W), norm="ortho")  # (B, C, H, W)

    def fold_bn(self) -> None:
        """Inference only (:func:`kpwork.torchkit.fuse_conv_bn`): the BatchNorm into the conv."""
        self.conv, self.bn = knn.scale_conv(self.conv, self.bn, True), nn.Identity()


class FFC(nn.Module):
    """Fast Fourier convolution (Chi et al. 2020, as in LaMa): a local branch (3x3 convs) and a
    global branch (spectral transform), exchanging information both ways."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.cl = c // 2
        self.cg = c - self.cl
        self.ll = nn.Conv2d(self.cl, self.cl, 3, padding=1, bias=False)
        self.gl = nn.Conv2d(self.cg, self.cl, 3, padding=1, bias=False)
        self.lg = nn.Conv2d(self.cl, self.cg, 3, padding=1, bias=False)
        self.pre = nn.Sequential(
            nn.Conv2d(self.cg, self.cg // 2, 1, bias=False), nn.BatchNorm2d(self.cg // 2), nn.GELU()
        )
        self.fu = FourierUnit(self.cg // 2)
        self.post = nn.Conv2d(self.cg // 2, self.cg, 1, bias=False)
        self.bn_l, self.bn_g = nn.BatchNorm2d(self.cl), nn.BatchNorm2d(self.cg)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        xl, xg = x[:, : self.cl], x[:, self.cl :]
        p = self.pre(xg)
        yl = self.ll(xl) + self.gl(xg)
        yg = self.lg(xl) + self.post(p + self.fu(p))
        return F.gelu(torch.cat([self.bn_l(yl), self.bn_g(yg)], dim=1))

    def fold_bn(self) -> None:
        """Inference only (:func:`kpwork.torchkit.fuse_conv_bn`): each output BatchNorm into the
        convolutions summed before it (its shift into one of them)."""
        self.ll, self.gl = (
            knn.scale_conv(self.ll, self.bn_l, True),
            knn.scale_conv(self.gl, self.bn_l, False),
        )
        self.lg, self.post = (
            knn.scale_conv(self.lg, self.bn_g, True),
            knn.scale_conv(self.post, self.bn_g, False),
        )
        self.bn_l, self.bn_g = nn.Identity(), nn.Identity()


class FFCResBlock(nn.Module):
    def __init__(self, c: int) -> None:
        super().__init__()
        self.a, self.b = FFC(c), FFC(c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.b(self.a(x))


@dataclass(frozen=True)
class NetConfig:
    width: int = 16  # channels at full resolution; x2 and x4 below
    blocks: int = 4  # FFC residual blocks at 1/4 resolution
    crop_px: int = 160  # training crop; inference crops are at least this
    # stride-2 kernel of the encoder: 4 centres an output cell between its input pixels,
    # where the decoder's bilinear upsampling (align_corners=False) puts it back; 3, the
    # checkpoints before 2026-12-17, centres it on a pixel, so that each level's features
    # came back displaced by half a pixel of that level against the skip connection
    # (kpwork.torchkit.down_conv). The half-pixel offset the fills still showed after that was the
    # old fill_offset's own bias (see fill_offset).
    down_kernel: int = 4
    # resolution the net works at, as a fraction of the image's (1, 1/2 or 1/4): windows and
    # training patches are area-downscaled by it and the fill bilinearly upscaled back.
    # Notebook 04's detector reads images at a quarter of their size, where a fill needs its
    # low frequencies right. At 1/2 a training step took 0.34 s against 0.84 s here (the
    # batches' loading and masks do not shrink with it).
    scale: float = 0.25
    # below full scale, the mask channel carries each net pixel's masked share of its cell
    # instead of 1: the binary grown mask puts its centroid 0.48 px RMS from the marker's
    # centre (the keypoint) at 1/4, and the fill paints the joint about half-way towards
    # it (README, "The fill paints the joint where its mask is"). In one trial the
    # detector trained on its fill erred as much as without it (0.801 against 0.807 px),
    # so it is off by default; the checkpoints made before it load without it.
    soft_mask: bool = False
    # the marker ids whose detections the net reads beside the mask (markers.marker_map: each
    # masked pixel's coordinates in its marker's plane and a one-hot of the id, 2 + len
    # channels); empty: the mask alone, as the checkpoints made before it. In one trial the
    # detector trained on its fill erred as much as without it (0.804 against 0.776 px;
    # README, "The markers' pose does not improve the fill"), so it is off by default.
    marker_ids: tuple = ()
    # the net reads, beside the mask, an exemplar fill (kpwork.exemplar: the clean renders of
    # the training configurations whose markers' surroundings look most alike, warped into
    # place; stages.inpainting.record_exemplar_map) and learns to correct it: 4 channels,
    # the exemplar's RGB - 0.5 and 1 inside the mask (0 where a sample has none). Off: the
    # checkpoints made before it.
    exemplar: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "marker_ids", tuple(int(i) for i in self.marker_ids))
        if self.exemplar and self.marker_ids:
            raise InpaintError(
                "NetConfig: exemplar and marker_ids are two kinds of map; "
                f"set one (marker_ids {self.marker_ids})"
            )
        if self.scale not in (1.0, 0.5, 0.25):
            raise InpaintError(f"NetConfig.scale must be 1, 0.5 or 0.25, got {self.scale!r}")
        if self.crop_px * self.scale % 4:
            raise InpaintError(
                f"NetConfig.crop_px {self.crop_px} x scale {self.scale} must be a "
                "multiple of 4 (the net halves it twice)"
            )

    @property
    def map_channels(self) -> int:
        """Channels of the map the net reads beside the mask (0: none): the marker map's
        or the exemplar's."""
        if self.exemplar:
            return EXEMPLAR_CHANNELS
        return 2 + len(self.marker_ids) if self.marker_ids else 0

    @property
    def multiple(self) -> int:
        """Window sides in image pixels must be multiples of this."""
        return int(round(4 / self.scale))


class InpaintNet(nn.Module):
    """Masked image (B, 4 + map_channels, H, W) in, RGB (B, 3, H, W) in [0, 1] out; H, W
    multiples of 4.

    Encoder to 1/4 resolution, FFC residual blocks there, decoder with skip connections.
    Convolutions pad with zeros, not LaMa's reflection: the crops carry context around every
    mask, and the reflection pad cost 17 % of the inference time on this CPU.
    """

    def __init__(self, cfg: NetConfig = NetConfig()) -> None:
        super().__init__()
        c = cfg.width

        def conv(i, o, k=3, s=1):
            return nn.Sequential(nn.Conv2d(i, o, k, s, k // 2), nn.BatchNorm2d(o), nn.GELU())

        self.e0 = conv(4 + cfg.map_channels, c, 5)  # (B, c, H, W)

        def down(i, o):
            return nn.Sequential(knn.down_conv(i, o, cfg.down_kernel), nn.BatchNorm2d(o), nn.GELU())

        self.e1 = down(c, 2 * c)  # (B, 2c, H/2, W/2)
        self.e2 = down(2 * c, 4 * c)  # (B, 4c, H/4, W/4)
        self.body = nn.Sequential(*[FFCResBlock(4 * c) for _ in range(cfg.blocks)])
        self.d1 = conv(4 * c + 2 * c, 2 * c)  # after x2 upsampling, with skip e1
        self.d0 = conv(2 * c + c, c)  # after x2 upsampling, with skip e0
        self.out = nn.Conv2d(c, 3, 3, padding=1)
        self.exemplar = cfg.exemplar
        if cfg.exemplar:  # a correction of the exemplar, zero at the start: the net begins
            self.delta = nn.Conv2d(c, 3, 3, padding=1)  # where the exemplar is
            nn.init.zeros_(self.delta.weight)
            nn.init.zeros_(self.delta.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e0 = self.e0(x)
        e1 = self.e1(e0)
        z = self.body(self.e2(e1))
        z = self.d1(torch.cat([F.interpolate(z, scale_factor=2, mode="bilinear"), e1], 1))
        z = self.d0(torch.cat([F.interpolate(z, scale_factor=2, mode="bilinear"), e0], 1))
        free = torch.sigmoid(self.out(z))
        if not self.exemplar:
            return free
        # where an exemplar lies (its presence channel, 0 outside the mask) the output is the
        # exemplar plus a learned correction, elsewhere the net's own fill
        ex, pres = x[:, 4:7] + 0.5, x[:, 7:8]
        return pres * (ex + self.delta(z)) + (1 - pres) * free
