"""A compact instance segmenter in plain torch: class per pixel, instance centres, offsets.

Seed 003 trains Detectron's Mask R-CNN; torchvision (whose Mask R-CNN a torch workbook would
take) does not import here, and a two-stage detector with RoIAlign is far more code than this
job needs. This one is bottom-up, as Panoptic-DeepLab is: a small U-Net predicts, per pixel,
the class (background or one of the objects), a heat map peaking at each instance's mask
centroid and the offset from the pixel to its instance's centroid. Instances are the peaks of
the foreground pixels' votes (pixel + offset); each foreground pixel joins the centre nearest
to its vote. Boxes are the masks' boxes, as COCOeval's ``bbox`` scores them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from . import torchkit

OFFSET_SCALE_PX = 32.0  # offsets are regressed in units of this many pixels


def _block(i: int, o: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(i, o, 3, padding=1, bias=False),
        nn.BatchNorm2d(o),
        nn.ReLU(inplace=True),
        nn.Conv2d(o, o, 3, padding=1, bias=False),
        nn.BatchNorm2d(o),
        nn.ReLU(inplace=True),
    )


class SegNet(nn.Module):
    """U-Net: (B, 3, H, W) image in [0, 1] -> (B, n_classes + 1 + 1 + 2, H, W): class logits
    (0 = background), centre heat map, offsets (dy, dx) / OFFSET_SCALE_PX. H, W multiples of
    2 ** (len(widths) - 1)."""

    def __init__(self, n_classes: int, widths: tuple[int, ...] = (16, 32, 64, 96)) -> None:
        super().__init__()
        self.n_classes = n_classes
        self.stem = _block(3, widths[0])
        self.down = nn.ModuleList(
            nn.Sequential(
                torchkit.down_conv(a, b), nn.BatchNorm2d(b), nn.ReLU(inplace=True), _block(b, b)
            )
            for a, b in zip(widths, widths[1:], strict=False)
        )
        self.up = nn.ModuleList(
            _block(b + a, a) for a, b in zip(widths[-2::-1], widths[:0:-1], strict=True)
        )
        self.head = nn.Conv2d(widths[0], n_classes + 4, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = [self.stem(x)]  # (B, w0, H, W)
        for d in self.down:
            skips.append(d(skips[-1]))  # halves H, W per level
        y = skips.pop()
        for u in self.up:
            s = skips.pop()
            y = u(
                torch.cat(
                    [F.interpolate(y, size=s.shape[-2:], mode="bilinear", align_corners=False), s],
                    1,
                )
            )
        return self.head(y)  # (B, C + 4, H, W)


def targets(
    masks: np.ndarray, classes: np.ndarray, size_px: tuple[int, int], sigma_px: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training targets of one image's instances.

    masks : (n, H, W) bool, disjoint. classes : (n,) class indices (0-based).
    Returns semantic (H, W) int64 (0 background, class + 1), heat (H, W) float32 (a Gaussian
    of ``sigma_px`` at each mask's centroid, their maximum) and offsets (2, H, W) float32,
    (centroid - pixel) / OFFSET_SCALE_PX on each instance's pixels, 0 elsewhere.
    """
    H, W = size_px
    sem = np.zeros((H, W), np.int64)
    heat = np.zeros((H, W), np.float32)
    off = np.zeros((2, H, W), np.float32)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    for m, c in zip(masks, classes, strict=True):
        ys, xs = np.nonzero(m)
        if ys.size == 0:
            continue
        cy, cx = ys.mean(), xs.mean()
        sem[m] = int(c) + 1
        heat = np.maximum(heat, np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * sigma_px**2)))
        off[0][m] = (cy - ys) / OFFSET_SCALE_PX
        off[1][m] = (cx - xs) / OFFSET_SCALE_PX
    return sem, heat, off


def loss_terms(
    out: torch.Tensor,
    sem: torch.Tensor,
    heat: torch.Tensor,
    off: torch.Tensor,
    w_heat: float,
    w_offset: float,
) -> dict[str, torch.Tensor]:
    """Cross-entropy of the classes, mean-squared heat-map error (times ``w_heat``), L1 of the
    offsets on foreground pixels (times ``w_offset``), and their sum ``total``."""
    C = out.shape[1] - 3
    ce = F.cross_entropy(out[:, :C], sem)
    h = F.mse_loss(out[:, C], heat) * w_heat
    fg = (sem > 0).unsqueeze(1).float()
    o = (torch.abs(out[:, C + 1 :] - off) * fg).sum() / fg.sum().clamp_min(1.0) * w_offset
    return {"class": ce, "heat": h, "offset": o, "total": ce + h + o}


@dataclass
class Instances:
    """Predicted instances of one image: masks (n, H, W) bool, classes (n,) 0-based, scores
    (n,) in [0, 1]."""

    masks: np.ndarray
    classes: np.ndarray
    scores: np.ndarray


#: how an instance's score for COCO's ranking is made (chosen on validation by the stage)
SCORES = ("votes", "class", "heat")


def vote_map(ty: np.ndarray, tx: np.ndarray, size_px: tuple[int, int], sigma_px: float):
    """(H, W) float: the votes ``(ty, tx)`` (pixels, any shape) rounded to pixels, counted and
    smoothed by a Gaussian of ``sigma_px`` scaled so that n coincident votes peak at n
    (scipy's filter; a vote off the image counts at the nearest border pixel)."""
    from scipy import ndimage

    H, W = size_px
    acc = np.zeros((H, W))
    iy = np.clip(np.rint(ty).astype(int), 0, H - 1)
    ix = np.clip(np.rint(tx).astype(int), 0, W - 1)
    np.add.at(acc, (iy.ravel(), ix.ravel()), 1.0)
    if sigma_px <= 0:
        return acc
    return ndimage.gaussian_filter(acc, sigma_px, mode="constant") * (2 * np.pi * sigma_px**2)


def group(
    out: np.ndarray,
    n_classes: int,
    vote_thresh: float,
    nms_px: int,
    min_area_px: int,
    score: str = "votes",
    vote_sigma_px: float = 1.0,
    near_px: float = 3.0,
    max_instances: int = 20,
) -> Instances:
    """Instances from one image's net output ``out`` (C + 4, H, W).

    Foreground: pixels whose background probability is below one half. Each votes for its
    instance's centre at pixel + offset; centres are the maxima of the smoothed
    :func:`vote_map` over a ``nms_px`` window holding more than ``vote_thresh`` votes (at
    most ``max_instances``), and each foreground pixel joins the centre nearest to its vote.
    Centres come from the offsets' votes rather than the heat map's peaks because a short
    training leaves the heat map low and flat while the offsets already point within a few
    pixels (docs/findings/keypoint-discovery.md).
    An instance's class is the most probable over its pixels; its score, by ``score``:
    ``votes`` the share of its pixels voting within ``near_px`` of its centre times that
    class's mean probability, ``class`` the probability alone, ``heat`` the heat map at the
    centre times it. Instances under ``min_area_px`` pixels are dropped.
    """
    if score not in SCORES:
        raise ValueError(f"score must be one of {SCORES}, got {score!r}")
    C = n_classes + 1
    prob = torch.softmax(torch.from_numpy(out[:C]), 0).numpy()  # (C, H, W)
    H, W = out.shape[1:]
    empty = Instances(np.zeros((0, H, W), bool), np.zeros(0, int), np.zeros(0))
    ys, xs = np.nonzero(prob[0] < 0.5)
    if ys.size == 0:
        return empty
    ty = ys + out[C + 1, ys, xs] * OFFSET_SCALE_PX
    tx = xs + out[C + 2, ys, xs] * OFFSET_SCALE_PX
    acc = vote_map(ty, tx, (H, W), vote_sigma_px)
    pooled = F.max_pool2d(torch.from_numpy(acc)[None, None], nms_px, 1, nms_px // 2)[0, 0]
    py, px = np.nonzero((acc == pooled.numpy()) & (acc > vote_thresh))
    if py.size == 0:
        return empty
    order = np.argsort(-acc[py, px], kind="stable")[:max_instances]
    py, px = py[order], px[order]
    d2 = (ty[:, None] - py[None]) ** 2 + (tx[:, None] - px[None]) ** 2  # (pixels, centres)
    who = d2.argmin(1)
    masks, classes, scores = [], [], []
    for k in range(py.size):
        sel = who == k
        if sel.sum() < min_area_px:
            continue
        m = np.zeros((H, W), bool)
        m[ys[sel], xs[sel]] = True
        cp = prob[1:, ys[sel], xs[sel]].mean(1)  # (n_classes,)
        c = int(cp.argmax())
        if score == "votes":
            s = float((d2[sel, k] < near_px**2).mean() * cp[c])
        elif score == "class":
            s = float(cp[c])
        else:
            s = float(np.clip(out[C, py[k], px[k]], 0, 1) * cp[c])
        masks.append(m)
        classes.append(c)
        scores.append(s)
    if not masks:
        return empty
    return Instances(np.stack(masks), np.array(classes), np.array(scores))


def to_tensor(images: np.ndarray) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, H, W) float in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float() / 255.0


@dataclass
class TrainResult:
    net: SegNet
    history: list[dict]
    steps_done: int
    train_s: float


def train(
    images: np.ndarray,
    sem: np.ndarray,
    heat: np.ndarray,
    off: np.ndarray,
    n_classes: int,
    steps: int,
    batch: int,
    lr: float,
    seed: int,
    threads: int,
    w_heat: float,
    w_offset: float,
    widths: tuple[int, ...],
    log_every: int = 50,
) -> TrainResult:
    """Train a :class:`SegNet` for exactly ``steps`` steps on the arrays of :func:`targets`
    (images (N, H, W, 3) uint8), batches drawn with ``seed``, horizontal flips at random."""
    if len(images) < 1:
        raise ValueError("the segmenter needs at least one training image")
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    hist: list[dict] = []
    with torchkit.reproducible(seed, threads):
        net = SegNet(n_classes, widths)
        opt, sched = torchkit.optimiser(net.parameters(), lr, steps)
        net.train()
        for step in range(steps):
            idx = rng.integers(0, len(images), batch)
            x, s, h, o = (
                to_tensor(images[idx]),
                torch.from_numpy(sem[idx]),
                torch.from_numpy(heat[idx]),
                torch.from_numpy(off[idx]),
            )
            if rng.random() < 0.5:  # a mirrored image: offsets' x flips sign
                x, s, h, o = x.flip(-1), s.flip(-1), h.flip(-1), o.flip(-1)
                o = torch.stack([o[:, 0], -o[:, 1]], 1)
            terms = loss_terms(net(x), s, h, o, w_heat, w_offset)
            opt.zero_grad(set_to_none=True)
            terms["total"].backward()
            opt.step()
            sched.step()
            if step % log_every == 0 or step == steps - 1:
                hist.append({"step": step, **{k: float(v.detach()) for k, v in terms.items()}})
    net.eval()
    return TrainResult(net, hist, steps, time.perf_counter() - t0)


@torch.no_grad()
def predict(
    net: SegNet,
    images: np.ndarray,
    vote_thresh: float,
    nms_px: int,
    min_area_px: int,
    score: str = "votes",
    batch: int = 16,
    flip: bool = False,
) -> list[Instances]:
    """:func:`group` of the net's output (:func:`outputs`, ``flip`` as there) on each of
    ``images`` (N, H, W, 3) uint8."""
    return [
        group(o, net.n_classes, vote_thresh, nms_px, min_area_px, score)
        for o in outputs(net, images, batch, flip)
    ]


@torch.no_grad()
def outputs(net: SegNet, images: np.ndarray, batch: int = 16, flip: bool = False) -> np.ndarray:
    """(N, C + 4, H, W) the net's raw output on ``images`` (N, H, W, 3) uint8, so that several
    decodings (a threshold ladder) read one forward pass. ``flip``: the mean of the output and
    the mirrored output of the mirrored image (its x offset negated), the flips the net was
    trained with."""
    net.eval()
    out = []
    for i in range(0, len(images), batch):
        x = to_tensor(images[i : i + batch])
        y = net(x)
        if flip:
            yf = net(x.flip(-1)).flip(-1)
            yf[:, -1] = -yf[:, -1]  # the x offset of a mirrored image points the other way
            y = (y + yf) / 2
        out.append(y.numpy())
    return np.concatenate(out)
