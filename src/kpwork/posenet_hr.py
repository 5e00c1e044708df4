"""The person-keypoint net of :mod:`kpwork.posenet` with anti-aliased crops and an OKS-ranked
instance score.

:mod:`kpwork.posenet` cuts its crops with bilinear ``warpAffine``, which samples the image
without a low-pass filter: a person box of 150 px shrunk into a 64 px crop aliases its edges
and the painted face points, so where a keypoint sits between pixels is partly lost before
the net sees it. Here each crop is cut from the image blurred by the Gaussian a resampling by
that factor needs (:func:`crop`; ``cv2.warpAffine`` has no area filter, ``cv2.resize``'s
``INTER_AREA`` no rotation), at any crop size.

The detector also returns, per keypoint, the OKS its own heatmap expects
(:func:`expected_oks`): the spatial softmax's probability weighted by the OKS kernel about the
decoded peak. Their mean ranks the people for COCO AP, which sorts detections by score:
an instance score that follows OKS raises AP at the same keypoints. The person scale ``s`` of
the kernel is a fixed fraction of the crop (``scale_frac``, measured on the training renders:
the median of the square root of a person's segment area over its crop side).

Shapes as in :mod:`kpwork.posenet`: crops (B, S, S, 3) uint8, heatmaps (B, K, S/2, S/2).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from . import posenet as pn
from . import torchkit
from .posenet import TrainConfig  # noqa: F401  (the same training settings)

#: pycocotools' person keypoint sigmas (COCO order); the OKS kernel's width is 2 sigma s
COCO_SIGMAS = (
    np.array(
        [0.26, 0.25, 0.25, 0.35, 0.35, 0.79, 0.79, 0.72, 0.72]
        + [0.62, 0.62, 1.07, 1.07, 0.87, 0.87, 0.89, 0.89]
    )
    / 10.0
)


@dataclass(frozen=True)
class NetConfig(pn.NetConfig):
    """:class:`kpwork.posenet.NetConfig` plus ``antialias`` (blur before resampling) and
    ``scale_frac`` (the OKS scale ``s`` over the crop side, for :func:`expected_oks`)."""

    size: int = 96  # notebook 08's crops: at 64 px a heat-map cell is 4.7 image px
    width: int = 24  # notebook 08's net: 24 channels scored above 16 on validation
    pad: float = 1.1  # notebook 08's crops: 1.0-1.1 scored above 1.25 on validation
    antialias: bool = True
    scale_frac: float = 0.27


def blur_sigma(A: np.ndarray) -> float:
    """The Gaussian (source pixels) that low-passes an image before the affine ``A`` (2, 3)
    shrinks it: ``(d - 1) / 2`` for a shrink by ``d`` (scikit-image's ``rescale`` rule), 0
    when ``A`` enlarges."""
    d = 1.0 / np.sqrt(abs(np.linalg.det(np.asarray(A, float)[:, :2])))
    return max(0.0, (d - 1.0) / 2.0)


def crop(
    image: np.ndarray, A: np.ndarray, size: int, antialias: bool = True, border=(120, 120, 120)
) -> np.ndarray:
    """(size, size, 3) crop of ``image`` through the affine ``A`` (image -> crop pixels, pixel
    centres at integers), low-passed first when ``A`` shrinks and ``antialias`` is set."""
    s = blur_sigma(A) if antialias else 0.0
    if s > 0.05:
        image = cv2.GaussianBlur(image, (0, 0), s, borderType=cv2.BORDER_REPLICATE)
    return pn.crop(image, A, size, border)


def make_patch(
    image: np.ndarray, box, uv: np.ndarray, cfg: NetConfig, store_scale: float = 1.3
) -> tuple[np.ndarray, np.ndarray]:
    """One person's training patch (2 * size px, ``store_scale`` times the crop's context),
    anti-aliased like the crops (:func:`crop`)."""
    P = 2 * cfg.size
    A = pn.crop_transform(box, P, cfg.pad * store_scale)
    return crop(image, A, P, cfg.antialias), pn.apply_affine(A, uv)


def expected_oks(
    prob: np.ndarray, peak_cells: np.ndarray, s_cells: float, sigmas=COCO_SIGMAS
) -> np.ndarray:
    """(B, K) the OKS each keypoint's heatmap expects of its decoded peak.

    Parameters
    ----------
    prob : (B, K, n, n) spatial softmax of each keypoint (sums to 1 per map).
    peak_cells : (B, K, 2) decoded x, y (heatmap cells).
    s_cells : the OKS person scale in heatmap cells.
    sigmas : (K,) COCO sigmas (the kernel is exp(-d^2 / (2 s^2 (2 sigma)^2))).
    """
    B, K, n, _ = prob.shape
    g = np.arange(n, dtype=np.float64)
    dx2 = (g[None, None, None, :] - peak_cells[..., 0, None, None]) ** 2  # (B, K, 1, n)
    dy2 = (g[None, None, :, None] - peak_cells[..., 1, None, None]) ** 2  # (B, K, n, 1)
    var = (s_cells * 2 * np.asarray(sigmas, float)) ** 2  # (K,)
    kern = np.exp(-(dx2 + dy2) / (2 * var[None, :, None, None]))
    return (prob * kern).sum(axis=(-2, -1))


def sample_batch(
    pt: pn.Patches, idx: np.ndarray, cfg: NetConfig, tc: pn.TrainConfig, rng: np.random.Generator
):
    """(crops (B, S, S, 3) uint8, uv (B, K, 2) crop px, w (B, K)) of patches ``idx`` under
    random scale, shift, turn, gain, offset and noise: :func:`kpwork.posenet`'s sampling with
    anti-aliased crops."""
    P = pt.images.shape[1]
    S = cfg.size
    crops = np.empty((len(idx), S, S, 3), np.uint8)
    uv = np.empty((len(idx), cfg.keypoints, 2))
    h = P / (2 * pt.store_scale)  # the patch is the crop at store_scale
    box = np.array([-h, -h, h, h]) + (P - 1) / 2
    for j, i in enumerate(idx):
        A = pn.crop_transform(
            box,
            S,
            1.0,
            scale=1 + rng.uniform(-1, 1) * tc.jitter_scale,
            shift=rng.uniform(-1, 1, 2) * tc.jitter_shift,
            rot_rad=np.radians(rng.uniform(-1, 1) * tc.jitter_rot_deg),
        )
        img = crop(pt.images[i], A, S, cfg.antialias).astype(np.float32)
        img = img * rng.uniform(0.8, 1.2) + rng.uniform(-20, 20) + rng.normal(0, 3, img.shape)
        crops[j] = np.clip(img, 0, 255).astype(np.uint8)
        uv[j] = pn.apply_affine(A, pt.uv[i])
    inside = ((uv >= 0) & (uv <= S - 1)).all(-1)
    w = ((pt.v[idx] > 0) & inside).astype(np.float32)
    return crops, uv, w


def train(
    pt: pn.Patches, cfg: NetConfig, tc: pn.TrainConfig, log_every: int = 50
) -> tuple[pn.PoseNet, dict]:
    """:func:`kpwork.posenet.train` (exactly ``tc.steps`` steps of each keypoint's
    spatial-softmax cross-entropy against its normalised Gaussian target) on anti-aliased
    crops (:func:`sample_batch`)."""
    return pn.train(pt, cfg, tc, log_every, sample_batch=sample_batch)


class PoseDetector:
    """Inference: (B, K, 4) per crop and keypoint: x, y (crop or image px), the heatmap's
    confidence (:func:`kpwork.posenet.decode_logits`) and its expected OKS
    (:func:`expected_oks`)."""

    def __init__(self, net: pn.PoseNet, cfg: NetConfig) -> None:
        self.net, self.cfg = net, cfg
        self._cache = torchkit.InferenceCache()

    def transform(self, box) -> np.ndarray:
        """(2, 3) the image-to-crop affine of a person box (x0, y0, x1, y1)."""
        return pn.crop_transform(box, self.cfg.size, self.cfg.pad)

    def crop(self, image: np.ndarray, box) -> tuple[np.ndarray, np.ndarray]:
        """The net's crop of one person box and its image-to-crop affine."""
        A = self.transform(box)
        return crop(image, A, self.cfg.size, self.cfg.antialias), A

    def predict_crops(self, crops: np.ndarray, peaks: int = 0):
        """(B, K, 4) crop-pixel x, y, confidence and expected OKS of (B, S, S, 3) uint8
        crops; with ``peaks`` > 0 also (B, K, peaks, 3) the largest local maxima of each
        heat map (crop-pixel x, y and score, :func:`kpwork.posenet.local_peaks`)."""
        K = self.cfg.keypoints
        if len(crops) == 0:
            out = np.zeros((0, K, 4))
            return (out, np.zeros((0, K, peaks, 3))) if peaks else out
        logits = self._cache(self.net, pn._to_tensor(crops)).numpy()
        out = np.empty(logits.shape[:2] + (4,))
        out[..., :3] = pn.decode_logits(logits)
        p = pn.softmax_maps(logits)
        s_cells = self.cfg.scale_frac * logits.shape[-1]
        sig = COCO_SIGMAS if K == len(COCO_SIGMAS) else np.full(K, COCO_SIGMAS.mean())
        out[..., 3] = expected_oks(p, out[..., :2], s_cells, sig)
        out[..., :2] = pn.cells_to_crop(out[..., :2])
        if not peaks:
            return out
        pk = pn.local_peaks(logits, peaks)
        pk[..., :2] = pn.cells_to_crop(pk[..., :2])
        return out, pk

    def predict(self, image: np.ndarray, boxes) -> np.ndarray:
        """(P, K, 4) image-pixel x, y, confidence and expected OKS of each person box."""
        S = self.cfg.size
        cut = [self.crop(image, b) for b in boxes]
        crops = np.stack([c for c, _ in cut]) if cut else np.zeros((0, S, S, 3), np.uint8)
        out = self.predict_crops(crops)
        for p, (_, A) in enumerate(cut):
            out[p, :, :2] = pn.apply_affine(pn.invert_affine(A), out[p, :, :2])
        return out

    def state(self) -> dict:
        return {"config": asdict(self.cfg), "state_dict": self.net.state_dict()}
