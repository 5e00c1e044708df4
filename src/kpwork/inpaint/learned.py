"""The learned inpainter at work: masks and maps at the net's scale, one window per mask region,
:class:`LearnedInpainter` (inference, saving, loading)."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
import torch

from .. import torchkit as knn
from .classical import InpaintError
from .net import InpaintNet, NetConfig


def downscale_masked(img: np.ndarray, mask: np.ndarray, scale: float, coverage: bool = False):
    """((h, w, 3) uint8, (h, w) bool) downscaled by ``scale`` (sides divisible by 1/scale):
    the image by area, the mask to every cell that any masked pixel touches, so that an
    unmasked cell holds no masked pixel (no marker leaks into the net's context).
    With ``coverage`` also returns each cell's masked share, (h * scale, w * scale) float32
    (nonzero exactly where the grown mask is)."""
    mask = np.asarray(mask, bool)
    if scale == 1.0:
        return (img, mask, mask.astype(np.float32)) if coverage else (img, mask)
    h, w = mask.shape
    size = (int(round(w * scale)), int(round(h * scale)))
    small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    f = int(round(1 / scale))
    cells = mask.reshape(h // f, f, w // f, f)
    m = cells.any(axis=(1, 3))
    if coverage:
        return small, m, cells.mean(axis=(1, 3), dtype=np.float32)
    return small, m


def downscale_map(mmap: np.ndarray, scale: float) -> np.ndarray:
    """(h, w, C) marker map (markers.marker_map) area-averaged to the net's resolution: in a
    cell the plane coordinates average to about their value at its centre (the homography is
    near affine over a few pixels)."""
    if scale == 1.0:
        return np.asarray(mmap, np.float32)
    h, w = mmap.shape[:2]
    f = int(round(1 / scale))
    return np.asarray(mmap, np.float32).reshape(h // f, f, w // f, f, -1).mean(axis=(1, 3))


def _to_input(
    img: np.ndarray, m: np.ndarray, cov: np.ndarray | None = None, mmap: np.ndarray | None = None
) -> torch.Tensor:
    """(N, h, w, 3) uint8 and (N, h, w) bool -> (N, 4, h, w) float: masked RGB - 0.5, and the
    mask, or ``cov`` (N, h, w), the masked share of each pixel, where given (NetConfig.soft_mask);
    with ``mmap`` (N, h, w, C), the marker map, also its C channels inside the mask."""
    x = torch.from_numpy(img).float().div_(255.0).permute(0, 3, 1, 2)  # (N, 3, h, w)
    mm = torch.from_numpy(m.astype(np.float32))[:, None]  # (N, 1, h, w)
    ch = mm if cov is None else torch.from_numpy(np.asarray(cov, np.float32))[:, None]
    parts = [(x - 0.5) * (1 - mm), ch]
    if mmap is not None:
        parts.append(torch.from_numpy(np.asarray(mmap, np.float32)).permute(0, 3, 1, 2) * mm)
    return torch.cat(parts, dim=1)


def crop_windows(mask: np.ndarray, min_crop_px: int, context_px: int = 24, multiple: int = 4):
    """Windows (x0, y0, w, h) covering every connected mask region with context.

    Regions whose context boxes overlap are merged. Each window is the region's box grown by
    ``context_px`` on every side, at least ``min_crop_px`` on each side, its sides multiples of
    ``multiple`` for the network (4; 8 for a net at half resolution); a window at the border
    is shifted inside the image (never padded).
    Rectangles, not squares: an elongated region (a marker seen obliquely, two merged
    markers) costs its own area, which is 16 % less network input than squares on the test
    images (and an in-mask PSNR no worse).
    """
    H, W = mask.shape
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    boxes = [list(stats[i, :4]) for i in range(1, n)]  # x, y, w, h
    boxes = [[x, y, x + w, y + h] for x, y, w, h in boxes]
    merged = True
    while merged:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                a, b = boxes[i], boxes[j]
                ga = [a[0] - context_px, a[1] - context_px, a[2] + context_px, a[3] + context_px]
                if ga[0] < b[2] and b[0] < ga[2] and ga[1] < b[3] and b[1] < ga[3]:
                    boxes[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break

    def span(a0: int, a1: int, n_px: int) -> tuple[int, int]:
        size = max(min_crop_px, a1 - a0 + 2 * context_px)
        size = min(int(math.ceil(size / multiple) * multiple), (n_px // multiple) * multiple)
        return int(np.clip(round((a0 + a1) / 2 - size / 2), 0, n_px - size)), size

    wins = []
    for x0, y0, x1, y1 in boxes:
        (wx, w), (wy, h) = span(x0, x1, W), span(y0, y1, H)
        wins.append((wx, wy, w, h))
    return wins


class LearnedInpainter:
    """A trained :class:`InpaintNet` with the crop-and-paste inference around each mask.

    The windows of one image run in parallel, one per thread, each on one intra-op thread:
    a window is too small for two threads to share its convolutions well on this 2-core CPU
    (kpwork's passive OpenMP threads pay a wake-up per operation, see :mod:`kpwork.torchkit`), but
    two windows at once use both cores (1.5x the images per second here). ``workers``
    defaults to torch's thread count, so a process pinned to one thread (the dataset
    workers of :mod:`kpwork.stages.inpainting`) runs its windows in turn.
    """

    def __init__(
        self,
        net: InpaintNet,
        cfg: NetConfig,
        device: str = "auto",
        meta: dict | None = None,
        workers: int | None = None,
    ) -> None:
        self.device = knn.device(device)
        self.net = net.to(self.device).eval()
        self.cfg = cfg
        self.meta = meta or {}
        self.timing: dict = {}  # seconds the training took (kpwork.torchkit.load_timing)
        self.workers = workers
        self._infer = knn.InferenceCache()  # BatchNorm folded, traced (kpwork.torchkit)
        self._pool: ThreadPoolExecutor | None = None
        self._pool_size = 0

    def _window(
        self, image: np.ndarray, m: np.ndarray, win: tuple, mmap: np.ndarray | None = None
    ) -> np.ndarray:
        x, y, w, h = win
        img, mm, *cov = downscale_masked(
            image[y : y + h, x : x + w],
            m[y : y + h, x : x + w],
            self.cfg.scale,
            coverage=self.cfg.soft_mask,
        )
        cov = cov[0][None] if cov else None
        mw = (
            None
            if mmap is None
            else downscale_map(mmap[y : y + h, x : x + w], self.cfg.scale)[None]
        )
        pred = self._infer(self.net, _to_input(img[None], mm[None], cov, mw).to(self.device))
        out = pred[0].permute(1, 2, 0).cpu().numpy() * 255  # (h * scale, w * scale, 3)
        if self.cfg.scale != 1.0 and self.cfg.exemplar:
            # the exemplar at full size plus the net's correction upscaled: the upscale would
            # blur the detail the exemplar brings. Where no exemplar lies, the net's own fill.
            ex_small = (mw[0, ..., :3] + 0.5) * 255
            ex = (mmap[y : y + h, x : x + w, :3] + 0.5) * 255
            pres = mmap[y : y + h, x : x + w, 3:4] > 0.5
            corr = (out - ex_small) * mm[..., None]  # the net's correction, on its mask only
            up = cv2.resize(np.concatenate([corr, out], -1), (w, h), interpolation=cv2.INTER_LINEAR)
            out = np.where(pres, ex + up[..., :3], up[..., 3:])
        elif self.cfg.scale != 1.0:
            out = cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR)
        return out.round().clip(0, 255).astype(np.uint8)

    @torch.no_grad()
    def inpaint(
        self, image: np.ndarray, mask: np.ndarray, marker_map: np.ndarray | None = None
    ) -> np.ndarray:
        """(H, W, 3) uint8 with the masked pixels predicted (use :func:`inpaint` for checks).
        A net that reads a map (``NetConfig.map_channels``) needs ``marker_map``, (H, W, C):
        :func:`kpwork.markers.marker_map` with its ``marker_ids``, or :func:`exemplar_map`
        for ``exemplar``."""
        m = np.asarray(mask) > 0
        C = self.cfg.map_channels
        if C and (marker_map is None or marker_map.shape != (*m.shape, C)):
            got = None if marker_map is None else marker_map.shape
            raise InpaintError(
                f"this inpainter reads a map of shape {(*m.shape, C)} (marker ids "
                f"{self.cfg.marker_ids}, exemplar {self.cfg.exemplar}); got {got}"
            )
        mmap = marker_map if C else None
        out = image.copy()
        wins = crop_windows(m, self.cfg.crop_px, multiple=self.cfg.multiple)
        if not wins:
            return out
        workers = self.workers or torch.get_num_threads()
        if self.device.type != "cpu" or workers == 1 or len(wins) == 1:
            preds = [self._window(image, m, w, mmap) for w in wins]
        else:
            if self._pool is None or self._pool_size != workers:
                self._pool = ThreadPoolExecutor(workers, thread_name_prefix="kpwork-inpaint")
                self._pool_size = workers
            order = sorted(range(len(wins)), key=lambda i: -wins[i][2] * wins[i][3])
            with knn.threads(1):  # largest first, so that the threads end together
                done = self._pool.map(lambda i: self._window(image, m, wins[i], mmap), order)
                by_idx = dict(zip(order, done, strict=True))
            preds = [by_idx[i] for i in range(len(wins))]
        for (x, y, w, h), p in zip(wins, preds, strict=True):
            k = m[y : y + h, x : x + w]
            out[y : y + h, x : x + w][k] = p[k]
        return out

    def save(self, path: str | Path) -> None:
        knn.save_checkpoint(
            path,
            {"config": asdict(self.cfg), "state_dict": self.net.state_dict(), "meta": self.meta},
            timing=self.timing,
        )

    @classmethod
    def load(cls, path: str | Path, device: str = "auto") -> LearnedInpainter:
        """The inpainter saved at ``path``; InpaintError names ``path`` when the file is
        missing, unreadable, another kind of checkpoint or its weights do not fit its config."""
        ck = knn.load_checkpoint(path, InpaintError, "inpainting model", kind="inpainter")
        try:
            cfg = NetConfig(**{"down_kernel": 3, **ck["config"]})  # older ones lack the field
            net = InpaintNet(cfg)
            net.load_state_dict(ck["state_dict"])
        except (KeyError, TypeError, ValueError, RuntimeError) as e:
            raise InpaintError(
                f"inpainting model {path} does not fit its own config: {type(e).__name__}: {e}"
            ) from e
        model = cls(net, cfg, device, ck.get("meta"))
        model.timing = knn.load_timing(path)
        return model
