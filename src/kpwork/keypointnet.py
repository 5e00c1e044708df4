"""KeypointNet-style keypoint discovery with seed 003's losses, in torch.

A network sees one masked object image and returns, for each of ``n_kp`` keypoints, a
probability map over image cells and a depth map; the keypoint is the map's expected pixel
(u, v) and expected depth z, so X = z K^-1 (u, v, 1) is a 3D point in the camera frame. Two
views L and R of a static object with known ``T_R_L = T_W_R^-1 T_W_L`` train it without a
label (seed 003 §3.3, after Suwajanakorn et al.'s KeypointNet):

- multi-view consistency: L's points moved by ``T_R_L`` and projected land on R's keypoints
  (and the other way), in image units of half the image width;
- relative pose: Procrustes on the two point sets (noise added) recovers ``R_R_L``; the loss is
  KeypointNet's angular distance ``2 asin(|R - R_true|_F / (2 sqrt 2))``;
- separation: ``max(0, delta - |X_i - X_j|^2)`` over keypoint pairs;
- silhouette: ``-log`` of each map's mass inside the object mask; variance: each map's spread;
- depth (SparKey's own): ``sum_i max(0, (z_i - c_s)^2 - r_s^2)``, the depths kept within the
  object's sphere (centre distance c_s, radius r_s, known from the capture).

The network is class-conditioned: one head of ``n_kp`` maps per object class, the class given
(by the segmenter at run time, by the capture in training). KeypointNet's own net is thirteen
dilated convolutions at the full 128 px; here six run on a 16 x 16 grid of cells (a 64 px
input over two stride-2 convolutions), which a 2-core CPU trains in minutes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from . import torchkit

DILATIONS = (1, 2, 4, 1, 2, 1)
STRIDE = 4  # input pixels per output cell (two stride-2 convolutions)


class KeypointNet(nn.Module):
    """(B, 3, S, S) masked image in [0, 1] and (B,) class -> prob logits and depth maps, each
    (B, n_kp, S/4, S/4)."""

    def __init__(
        self, n_kp: int, n_classes: int, width: int = 32, dilations: tuple[int, ...] = DILATIONS
    ) -> None:
        super().__init__()
        self.n_kp, self.n_classes = n_kp, n_classes
        half = max(8, width // 2)
        layers: list[nn.Module] = [
            torchkit.down_conv(3, half, bias=False),
            nn.BatchNorm2d(half),
            nn.LeakyReLU(0.1, inplace=True),
            torchkit.down_conv(half, width, bias=False),
            nn.BatchNorm2d(width),
            nn.LeakyReLU(0.1, inplace=True),
        ]
        for d in dilations:
            layers += [
                nn.Conv2d(width, width, 3, padding=d, dilation=d, bias=False),
                nn.BatchNorm2d(width),
                nn.LeakyReLU(0.1, inplace=True),
            ]
        self.body = nn.Sequential(*layers)
        self.head = nn.Conv2d(width, 2 * n_kp * n_classes, 1)

    def forward(self, x: torch.Tensor, cls: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        y = self.head(self.body(x))  # (B, 2 K C, h, w)
        B, _, h, w = y.shape
        y = y.view(B, self.n_classes, 2 * self.n_kp, h, w)[torch.arange(B), cls]  # (B, 2K, h, w)
        return y[:, : self.n_kp], y[:, self.n_kp :]


def cell_centres_px(cells: int, image_px: int) -> torch.Tensor:
    """(cells,) pixel coordinate, in an ``image_px`` image, of each output cell's centre: the
    output grid covers the image evenly (cell c spans pixels [c s, (c + 1) s), s = image/cells),
    the pixel-centre convention putting that cell's centre at ``(c + 0.5) s - 0.5``."""
    s = image_px / cells
    return (torch.arange(cells, dtype=torch.float32) + 0.5) * s - 0.5


def full_box(image_px: int, input_px: int) -> np.ndarray:
    """(3,) the crop box ``(x0, y0, s)`` of the whole captured image resized to the net's input:
    input pixel i's centre is captured pixel ``x0 + s (i + 0.5) - 0.5``."""
    return np.array([0.0, 0.0, image_px / input_px], np.float32)


@dataclass
class Keypoints:
    """Keypoints of a batch: uv (B, K, 2) pixels of the captured image, z (B, K) m, X (B, K,
    3) m in the camera frame, prob (B, K, h, w) maps, spread (B, K) variance in half-input
    units squared."""

    uv: torch.Tensor
    z: torch.Tensor
    X: torch.Tensor
    prob: torch.Tensor
    spread: torch.Tensor


def keypoints(
    logits: torch.Tensor,
    depth: torch.Tensor,
    K: torch.Tensor,
    image_px: int,
    box: torch.Tensor | None = None,
) -> Keypoints:
    """Expected (u, v) and z of each map (a softmax over its cells) and the 3D point they
    give through the intrinsics ``K`` (3, 3) of the ``image_px`` captured image.

    box : (B, 3) each input's crop ``(x0, y0, s)`` in the captured image (:func:`full_box`,
    :func:`masked_input`); None: the whole image (:func:`full_box` of every input).
    """
    B, n, h, w = logits.shape
    input_px = w * STRIDE
    if box is None:
        box = torch.from_numpy(full_box(image_px, input_px)).expand(B, 3)
    box = box.to(logits)
    prob = torch.softmax(logits.reshape(B, n, -1), -1).reshape(B, n, h, w)
    gx = (torch.arange(w, dtype=prob.dtype) + 0.5) * STRIDE  # cell centres, input pixel edges
    gy = (torch.arange(h, dtype=prob.dtype) + 0.5) * STRIDE
    ui = (prob.sum(2) * gx).sum(-1)  # (B, K) in the input
    vi = (prob.sum(3) * gy).sum(-1)
    z = (prob * depth).sum((2, 3))
    half = input_px / 2
    du = (gx.view(1, 1, 1, w) - ui[..., None, None]) / half
    dv = (gy.view(1, 1, h, 1) - vi[..., None, None]) / half
    spread = (prob * (du**2 + dv**2)).sum((2, 3))
    u = box[:, None, 0] + box[:, None, 2] * ui - 0.5  # captured image pixels
    v = box[:, None, 1] + box[:, None, 2] * vi - 0.5
    x = (u - K[0, 2]) / K[0, 0] * z
    y = (v - K[1, 2]) / K[1, 1] * z
    return Keypoints(torch.stack([u, v], -1), z, torch.stack([x, y, z], -1), prob, spread)


def maps_at(
    uv: np.ndarray, z: np.ndarray, box: np.ndarray, cells: int, sigma_cells: float = 0.7
) -> tuple[torch.Tensor, torch.Tensor]:
    """The inverse of :func:`keypoints`, for oracles: logits (N, K, cells, cells) of Gaussian
    maps of ``sigma_cells`` about the captured pixels ``uv`` (N, K, 2) through each input's
    crop ``box`` (N, 3), and depth maps (N, K, cells, cells) equal to ``z`` (N, K) m. Read
    back, they give ``uv`` and ``z`` to about 1e-3 px (a map near the crop's edge is cut off
    and pulled inwards)."""
    ui = (np.asarray(uv, float) + 0.5 - box[:, None, :2]) / box[:, None, 2:]  # input, edges
    g = (np.arange(cells) + 0.5) * STRIDE
    du = (g[None, None, None, :] - ui[..., 0, None, None]) / STRIDE  # (N, K, 1, cells)
    dv = (g[None, None, :, None] - ui[..., 1, None, None]) / STRIDE  # (N, K, cells, 1)
    logits = -(du**2 + dv**2) / (2 * sigma_cells**2)
    depth = np.broadcast_to(np.asarray(z, float)[..., None, None], logits.shape)
    return torch.tensor(logits, dtype=torch.float32), torch.tensor(depth, dtype=torch.float32)


def project(X: torch.Tensor, K: torch.Tensor, min_z: float = 1e-3) -> torch.Tensor:
    """(..., 3) camera-frame points -> (..., 2) pixels; depths clamped to ``min_z``."""
    z = X[..., 2].clamp_min(min_z)
    return torch.stack([K[0, 0] * X[..., 0] / z + K[0, 2], K[1, 1] * X[..., 1] / z + K[1, 2]], -1)


def transform(T: torch.Tensor, X: torch.Tensor) -> torch.Tensor:
    """(B, 4, 4) transforms applied to (B, K, 3) points."""
    return X @ T[:, :3, :3].transpose(1, 2) + T[:, None, :3, 3]


def procrustes(A: torch.Tensor, B: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Least-squares rigid fit B ≈ R A + t (Kabsch), batched: A, B (N, K, 3) -> R (N, 3, 3),
    t (N, 3). Differentiable through torch's SVD (in float64); coincident or collinear points
    leave R undetermined (the gradient then blows up, which the pose loss's noise prevents)."""
    dt = A.dtype
    A64, B64 = A.double(), B.double()
    ca, cb = A64.mean(1, keepdim=True), B64.mean(1, keepdim=True)
    H = (A64 - ca).transpose(1, 2) @ (B64 - cb)  # (N, 3, 3)
    U, _, Vh = torch.linalg.svd(H)
    V = Vh.transpose(1, 2)
    d = torch.sign(torch.linalg.det(V @ U.transpose(1, 2)))
    D = torch.diag_embed(torch.stack([torch.ones_like(d), torch.ones_like(d), d], -1))
    R = V @ D @ U.transpose(1, 2)
    t = cb[:, 0] - (R @ ca[:, 0, :, None])[..., 0]
    return R.to(dt), t.to(dt)


def angular_distance(R: torch.Tensor, R_true: torch.Tensor) -> torch.Tensor:
    """KeypointNet's pose loss, (N,): ``2 asin(|R - R_true|_F / (2 sqrt 2))``, the geodesic
    angle in radians (exactly, for rotations)."""
    f = torch.linalg.matrix_norm(R - R_true) / (2 * np.sqrt(2))
    return 2 * torch.asin(f.clamp(max=1 - 1e-7))


def separation(X: torch.Tensor, delta: float) -> torch.Tensor:
    """(B,) mean over ordered pairs i != j of ``max(0, delta - |X_i - X_j|^2)``."""
    n = X.shape[1]
    d2 = ((X[:, :, None] - X[:, None]) ** 2).sum(-1)  # (B, K, K)
    off = ~torch.eye(n, dtype=torch.bool, device=X.device)
    return F.relu(delta - d2)[:, off].mean(-1)


def depth_loss(z: torch.Tensor, centre_m: torch.Tensor, radius_m: torch.Tensor) -> torch.Tensor:
    """(B,) SparKey's ``sum_i max(0, (z_i - c_s)^2 - r_s^2)`` of (B, K) depths."""
    return F.relu((z - centre_m[:, None]) ** 2 - radius_m[:, None] ** 2).sum(-1)


@dataclass
class LossConfig:
    """Loss weights and constants; defaults are seed 003's Table 8."""

    pose: float = 1.0
    con: float = 10.0
    sep: float = 100.0
    sill: float = 2.0
    variance: float = 0.5
    depth: float = 1.0
    sep_delta: float = 0.001  # m^2
    noise: float = 0.01  # m, added to the points before Procrustes


def losses(
    kl: Keypoints,
    kr: Keypoints,
    T_R_L: torch.Tensor,
    K: torch.Tensor,
    image_px: int,
    mask_l: torch.Tensor,
    mask_r: torch.Tensor,
    centre_m: torch.Tensor,
    radius_m: torch.Tensor,
    cfg: LossConfig,
    gen: torch.Generator | None = None,
) -> dict[str, torch.Tensor]:
    """Each loss term (batch means, unweighted) and ``total`` (weighted by ``cfg``).

    mask_l, mask_r : (B, h, w) share of each output cell inside the object mask.
    """
    half = image_px / 2
    T_L_R = torch.linalg.inv(T_R_L)
    con = (((project(transform(T_R_L, kl.X), K) - kr.uv) / half) ** 2).sum(-1).mean(-1) + (
        ((project(transform(T_L_R, kr.X), K) - kl.uv) / half) ** 2
    ).sum(-1).mean(-1)
    noise_l = torch.randn(kl.X.shape, generator=gen) * cfg.noise
    noise_r = torch.randn(kr.X.shape, generator=gen) * cfg.noise
    R, _ = procrustes(kl.X + noise_l, kr.X + noise_r)
    pose = angular_distance(R, T_R_L[:, :3, :3])
    sep = separation(kl.X, cfg.sep_delta) + separation(kr.X, cfg.sep_delta)
    inside_l = (kl.prob * mask_l[:, None]).sum((2, 3))
    inside_r = (kr.prob * mask_r[:, None]).sum((2, 3))
    sill = -(torch.log(inside_l + 1e-8) + torch.log(inside_r + 1e-8)).mean(-1)
    var = (kl.spread + kr.spread).mean(-1)
    dep = depth_loss(kl.z, centre_m, radius_m) + depth_loss(kr.z, centre_m, radius_m)
    terms = {
        "con": con.mean() / 2,
        "pose": pose.mean(),
        "sep": sep.mean() / 2,
        "sill": sill.mean() / 2,
        "variance": var.mean() / 2,
        "depth": dep.mean() / 2,
    }
    terms["total"] = sum(getattr(cfg, k) * v for k, v in terms.items())
    return terms


@dataclass
class PairSet:
    """Training or evaluation pairs, all of one image size.

    images : (N, 2, S, S, 3) uint8 masked views (background 0) at the net's input size S.
    masks : (N, 2, h, w) float32 share of each output cell inside the object.
    T_R_L : (N, 4, 4). cls : (N,) int. centre_m, radius_m : (N,) the object's sphere as seen
    from the pair's cameras (distance to its centre, its radius). boxes : (N, 2, 3) each
    view's crop ``(x0, y0, s)`` in its captured image (:func:`masked_input`).
    """

    images: np.ndarray
    masks: np.ndarray
    T_R_L: np.ndarray
    cls: np.ndarray
    centre_m: np.ndarray
    radius_m: np.ndarray
    boxes: np.ndarray

    def __len__(self) -> int:
        return len(self.cls)


def occlude(
    images: torch.Tensor, masks_px: torch.Tensor, rng: np.random.Generator, rate: float
) -> torch.Tensor:
    """Seed 003's occlusion augmentation: with probability ``rate`` per image, a quarter of the
    object (a half-by-half rectangle of its box at a random corner) is blanked to background.
    images (B, 3, S, S); masks_px (B, S, S) bool. The silhouette target keeps the full mask,
    so keypoints under the blank are not penalised."""
    out = images.clone()
    for b in np.flatnonzero(rng.random(len(images)) < rate):
        ys, xs = torch.nonzero(masks_px[b], as_tuple=True)
        if ys.numel() == 0:
            continue
        y0, y1, x0, x1 = int(ys.min()), int(ys.max()) + 1, int(xs.min()), int(xs.max()) + 1
        hy, hx = max(1, (y1 - y0) // 2), max(1, (x1 - x0) // 2)
        ya = y0 if rng.random() < 0.5 else y1 - hy
        xa = x0 if rng.random() < 0.5 else x1 - hx
        out[b, :, ya : ya + hy, xa : xa + hx] = 0.0
    return out


@dataclass
class TrainConfig:
    steps: int
    batch: int
    lr: float
    seed: int
    threads: int
    width: int = 32
    occlusion_rate: float = 0.0
    loss: LossConfig = field(default_factory=LossConfig)
    log_every: int = 25


@dataclass
class TrainResult:
    net: KeypointNet
    history: list[dict]
    steps_done: int
    train_s: float
    nonfinite_steps: int


def _batch(ps: PairSet, idx: np.ndarray):
    x = torch.from_numpy(ps.images[idx]).float().permute(0, 1, 4, 2, 3) / 255.0  # (B,2,3,S,S)
    return (
        x,
        torch.from_numpy(ps.masks[idx]),
        torch.from_numpy(ps.T_R_L[idx]).float(),
        torch.from_numpy(ps.cls[idx]).long(),
        torch.from_numpy(ps.centre_m[idx]).float(),
        torch.from_numpy(ps.radius_m[idx]).float(),
        torch.from_numpy(ps.boxes[idx]).float(),
    )


def run_pairs(
    net: KeypointNet,
    x: torch.Tensor,
    cls: torch.Tensor,
    K: torch.Tensor,
    image_px: int,
    boxes: torch.Tensor,
) -> tuple[Keypoints, Keypoints]:
    """Both views of (B, 2, 3, S, S) pairs, crops ``boxes`` (B, 2, 3), through the net in one
    batch."""
    B = x.shape[0]
    logits, depth = net(x.reshape(2 * B, *x.shape[2:]), cls.repeat_interleave(2))
    kp = keypoints(logits, depth, K, image_px, boxes.reshape(2 * B, 3))

    def view(i: int) -> Keypoints:
        return Keypoints(
            *(t.reshape(B, 2, *t.shape[1:])[:, i] for t in (kp.uv, kp.z, kp.X, kp.prob, kp.spread))
        )

    return view(0), view(1)


def train(
    ps: PairSet, K: np.ndarray, image_px: int, n_kp: int, n_classes: int, cfg: TrainConfig
) -> TrainResult:
    """Train for exactly ``cfg.steps`` steps on random batches of ``ps``. A step whose loss or
    gradient is not finite is skipped (counted in ``nonfinite_steps``), as a diverging term
    would otherwise poison the weights: the ablations without a term are meant to show it."""
    rng = np.random.default_rng(cfg.seed)
    Kt = torch.as_tensor(K, dtype=torch.float32)
    t0 = time.perf_counter()
    hist: list[dict] = []
    bad = 0
    with torchkit.reproducible(cfg.seed, cfg.threads):
        gen = torch.Generator().manual_seed(cfg.seed)
        net = KeypointNet(n_kp, n_classes, cfg.width)
        opt, sched = torchkit.optimiser(net.parameters(), cfg.lr, cfg.steps)
        net.train()
        for step in range(cfg.steps):
            idx = rng.integers(0, len(ps), cfg.batch)
            x, m, T, cls, c, r, bx = _batch(ps, idx)
            if cfg.occlusion_rate > 0:
                S = x.shape[-1]
                px = x.reshape(-1, 3, S, S).amax(1) > 0
                x = occlude(x.reshape(-1, 3, S, S), px, rng, cfg.occlusion_rate).reshape(x.shape)
            kl, kr = run_pairs(net, x, cls, Kt, image_px, bx)
            terms = losses(kl, kr, T, Kt, image_px, m[:, 0], m[:, 1], c, r, cfg.loss, gen)
            opt.zero_grad(set_to_none=True)
            terms["total"].backward()
            grads_ok = all(p.grad is None or torch.isfinite(p.grad).all() for p in net.parameters())
            if torch.isfinite(terms["total"]) and grads_ok:
                torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
                opt.step()
            else:
                bad += 1
            sched.step()
            if step % cfg.log_every == 0 or step == cfg.steps - 1:
                hist.append({"step": step, **{k: float(v.detach()) for k, v in terms.items()}})
    net.eval()
    return TrainResult(net, hist, cfg.steps, time.perf_counter() - t0, bad)


@torch.no_grad()
def predict(
    net: KeypointNet,
    images: np.ndarray,
    cls: np.ndarray,
    K: np.ndarray,
    image_px: int,
    boxes: np.ndarray | None = None,
    batch: int = 64,
) -> dict[str, np.ndarray]:
    """Keypoints of single views: images (N, S, S, 3) uint8 masked inputs, their crops
    ``boxes`` (N, 3) (None: whole images) -> uv (N, K, 2) px, X (N, K, 3) m camera frame,
    z (N, K)."""
    net.eval()
    Kt = torch.as_tensor(K, dtype=torch.float32)
    uv, X = [], []
    for i in range(0, len(images), batch):
        x = torch.from_numpy(images[i : i + batch]).float().permute(0, 3, 1, 2) / 255.0
        bx = None if boxes is None else torch.from_numpy(boxes[i : i + batch]).float()
        kp = keypoints(*net(x, torch.from_numpy(cls[i : i + batch]).long()), Kt, image_px, bx)
        uv.append(kp.uv.numpy())
        X.append(kp.X.numpy())
    uv_, X_ = np.concatenate(uv), np.concatenate(X)
    return {"uv": uv_, "X": X_, "z": X_[..., 2]}


@torch.no_grad()
def evaluate(
    net: KeypointNet, ps: PairSet, K: np.ndarray, image_px: int, cfg: LossConfig, seed: int = 0
) -> dict[str, np.ndarray]:
    """Per pair of ``ps``: the relative rotation from Procrustes on the two predicted point
    sets against the true one (``rot_err_deg``), the mean reprojection error of L's points in
    R (``consistency_px``), the loss terms (``loss_<term>``, pose with ``cfg.noise``) and the
    per-view 3D keypoints ``X_l``, ``X_r`` (N, K, 3)."""
    net.eval()
    Kt = torch.as_tensor(K, dtype=torch.float32)
    gen = torch.Generator().manual_seed(seed)
    out: dict[str, list] = {}
    for i in range(0, len(ps), 32):
        x, m, T, cls, c, r, bx = _batch(ps, np.arange(i, min(i + 32, len(ps))))
        kl, kr = run_pairs(net, x, cls, Kt, image_px, bx)
        terms = losses(kl, kr, T, Kt, image_px, m[:, 0], m[:, 1], c, r, cfg, gen)
        R, _ = procrustes(kl.X, kr.X)
        ang = torch.rad2deg(angular_distance(R.double(), T[:, :3, :3].double()))
        reproj = torch.linalg.norm(project(transform(T, kl.X), Kt) - kr.uv, dim=-1).mean(-1)
        for k, v in (
            ("rot_err_deg", ang),
            ("consistency_px", reproj),
            ("X_l", kl.X),
            ("X_r", kr.X),
            ("uv_l", kl.uv),
            ("uv_r", kr.uv),
        ):
            out.setdefault(k, []).append(v.numpy())
        for k, v in terms.items():
            out.setdefault(f"loss_{k}", []).append(np.full(len(cls), float(v)))
    return {k: np.concatenate(v) for k, v in out.items()}


def distinct_count(X: np.ndarray, tol_m: float) -> int:
    """Number of distinct points among (K, 3) keypoints: groups of points joined by distances
    below ``tol_m`` (single linkage, scipy) count once."""
    from scipy.cluster.hierarchy import fcluster, linkage

    if len(X) < 2:
        return len(X)
    return int(fcluster(linkage(X, "single"), t=tol_m, criterion="distance").max())


def crop_box(mask: np.ndarray, input_px: int, margin: float) -> np.ndarray:
    """(3,) ``(x0, y0, s)``: the square about the (H, W) bool mask's box, its side the box's
    longer one grown by ``margin`` on each side, mapped onto ``input_px`` pixels (``s``
    captured pixels per input pixel); the whole image (:func:`full_box`) for an empty mask."""
    ys, xs = np.nonzero(mask)
    if ys.size == 0:
        return full_box(mask.shape[1], input_px)
    side = (1 + 2 * margin) * max(ys.max() + 1 - ys.min(), xs.max() + 1 - xs.min())
    cy, cx = (ys.min() + ys.max() + 1) / 2, (xs.min() + xs.max() + 1) / 2
    return np.array([cx - side / 2, cy - side / 2, side / input_px], np.float32)


def masked_input(
    rgb: np.ndarray, mask: np.ndarray, input_px: int, margin: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The net's input of one view and its crop box: the object's pixels of ``rgb`` (H, W, 3)
    uint8 (the rest 0), the whole image resized by area averaging (``margin`` None) or the
    square :func:`crop_box` about the mask resampled bilinearly, as (input_px, input_px, 3)
    uint8 and ``(x0, y0, s)`` (3,)."""
    import cv2

    img = rgb * mask[..., None].astype(np.uint8)
    if margin is None:
        small = cv2.resize(img, (input_px, input_px), interpolation=cv2.INTER_AREA)
        return small, full_box(mask.shape[1], input_px)
    box = crop_box(mask, input_px, margin)
    return _warp(img, box, input_px), box


def _warp(img: np.ndarray, box: np.ndarray, input_px: int) -> np.ndarray:
    """``img`` resampled onto the crop ``box``: input pixel i <- captured x0 + s (i + .5) - .5."""
    import cv2

    x0, y0, s = (float(b) for b in box)
    M = np.array([[s, 0.0, x0 + 0.5 * s - 0.5], [0.0, s, y0 + 0.5 * s - 0.5]])
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    return cv2.warpAffine(img, M, (input_px, input_px), flags=flags, borderValue=0)


def cell_share(mask: np.ndarray, cells: int, box: np.ndarray | None = None) -> np.ndarray:
    """(cells, cells) float32 share of each output cell inside the (H, W) bool mask, over the
    crop ``box`` (None: the whole image)."""
    import cv2

    m = mask.astype(np.float32)
    if box is not None:
        m = _warp(m, box, cells * STRIDE)
    return cv2.resize(m, (cells, cells), interpolation=cv2.INTER_AREA)


def pair_set(
    views: list[tuple], input_px: int, radius_m: float, margin: float | None = None
) -> PairSet:
    """A :class:`PairSet` of ``views``, a list of (L, R) :class:`kpwork.copypaste.View` of one
    object each; ``radius_m`` is the object's sphere radius; the sphere's centre is the world
    origin, so c_s is each camera's distance from it (the L camera's, both lie on one sphere).
    ``margin``: each view cropped about its mask (:func:`crop_box`); None: whole images.
    """
    imgs, masks, T, cls, centre, boxes = [], [], [], [], [], []
    cells = input_px // STRIDE
    for vl, vr in views:
        ib = [masked_input(v.rgb, v.mask, input_px, margin) for v in (vl, vr)]
        imgs.append(np.stack([i for i, _ in ib]))
        boxes.append(np.stack([b for _, b in ib]))
        masks.append(
            np.stack(
                [
                    cell_share(v.mask, cells, None if margin is None else b)
                    for v, (_, b) in zip((vl, vr), ib, strict=True)
                ]
            )
        )
        T.append(np.linalg.inv(vr.T_world_cam) @ vl.T_world_cam)
        cls.append(vl.cls)
        centre.append(np.linalg.norm(vl.T_world_cam[:3, 3]))
    n = len(views)
    return PairSet(
        np.stack(imgs),
        np.stack(masks).astype(np.float32),
        np.stack(T),
        np.array(cls, np.int64),
        np.array(centre, np.float32),
        np.full(n, radius_m, np.float32),
        np.stack(boxes).astype(np.float32),
    )
