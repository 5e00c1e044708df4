"""The two-stage :class:`Detector`: prediction, pass schedules, saving and loading."""

from __future__ import annotations

import time
from dataclasses import asdict, replace
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from .. import torchkit as knn
from .augmentation import hole_crop
from .coords import _to_tensor, coarse_cell_to_px, local_peak, local_soft_argmax
from .nets import CoarseNet, ContextNet, DetectorConfig, DetectorError, RefineNet


# ---------------------------------------------------------------------- the detector
class Detector:
    """The two trained stages; :meth:`predict` maps an RGB image to (K, 3) x, y, score."""

    def __init__(
        self,
        cfg: DetectorConfig,
        coarse: CoarseNet,
        refine: nn.Module,
        meta: dict | None = None,
        device: str = "auto",
        wide: ContextNet | None = None,
    ) -> None:
        self.cfg = cfg
        self.device = knn.device(device)
        self.coarse = coarse.to(self.device).eval()
        self.refine = refine.to(self.device).eval()
        self.wide = wide.to(self.device).eval() if wide is not None else None
        self.meta = meta or {}
        self.timing: dict = {}  # seconds the training took (kpwork.torchkit.load_timing)
        self._infer = knn.InferenceCache()  # BatchNorm folded, traced (kpwork.torchkit)

    @classmethod
    def new(cls, cfg: DetectorConfig) -> Detector:
        if cfg.hole and len(cfg.hole_radius_px) != cfg.n_keypoints:
            raise DetectorError(
                f"hole mode needs one hole_radius_px per keypoint "
                f"({cfg.n_keypoints}), got {cfg.hole_radius_px}"
            )
        if cfg.hole and cfg.refine_head == "regress":
            refine = ContextNet(
                cfg.n_keypoints, cfg.refine_width, int(round(cfg.crop_px * cfg.refine_scale))
            )
        elif cfg.refine_head == "heatmap":
            refine = RefineNet(
                cfg.n_keypoints, cfg.refine_width, 4 if cfg.hole else 3, cfg.down_kernel
            )
        else:
            raise DetectorError(
                f"refine_head {cfg.refine_head!r}: 'heatmap', or 'regress' with hole mode"
            )
        wide = None
        if cfg.wide_crop_px:
            if not cfg.hole or not cfg.wide_rho_px:
                raise DetectorError(
                    "a wide stage (wide_crop_px > 0) needs hole mode and "
                    f"wide_rho_px, got hole={cfg.hole}, {cfg.wide_rho_px}"
                )
            wide = ContextNet(
                cfg.n_keypoints, cfg.refine_width, int(round(cfg.wide_crop_px * cfg.wide_scale))
            )
        return cls(
            cfg, CoarseNet(cfg.n_keypoints, cfg.coarse_width, cfg.down_kernel), refine, wide=wide
        )

    def hole_stages(self):
        """Hole mode's context stages in order: (name, net, crop_px, scale, rho passes, head)."""
        c = self.cfg
        out = []
        if self.wide is not None:
            out.append(
                ("wide", self.wide, c.wide_crop_px, c.wide_scale, tuple(c.wide_rho_px), "regress")
            )
        out.append(
            ("refine", self.refine, c.crop_px, c.refine_scale, tuple(c.hole_rho_px), c.refine_head)
        )
        return out

    def with_passes(self, wide_rho_px=None, hole_rho_px=None) -> Detector:
        """The same trained nets with another pass schedule (hole mode): ``()`` skips a
        stage, ``None`` keeps it. Training drew rho over each schedule's range, so passes
        within that range need no retraining."""
        if not self.cfg.hole:
            raise DetectorError("pass schedules belong to hole mode; this detector is plain")
        c = self.cfg
        cfg = replace(
            c,
            wide_rho_px=c.wide_rho_px if wide_rho_px is None else tuple(wide_rho_px),
            hole_rho_px=c.hole_rho_px if hole_rho_px is None else tuple(hole_rho_px),
        )
        d = Detector(cfg, self.coarse, self.refine, self.meta, str(self.device), self.wide)
        d.timing = self.timing
        d._infer = self._infer  # the nets are shared, so are their inference copies
        return d

    def hole_radii(self, rho: float) -> np.ndarray:
        """(K,) hole radius per keypoint for an estimate error up to ``rho`` pixels (the
        footprint may also grow by the training augmentation's scale, 6 %)."""
        return 1.08 * np.asarray(self.cfg.hole_radius_px, float) + rho + 1.0

    def _check(self, img: np.ndarray) -> None:
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise DetectorError(f"image must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
        if tuple(img.shape[:2]) != tuple(self.cfg.image_hw):
            raise DetectorError(
                f"image is {img.shape[1]}x{img.shape[0]}, the detector was "
                f"trained on {self.cfg.image_hw[1]}x{self.cfg.image_hw[0]}"
            )

    def downscale(self, img: np.ndarray) -> np.ndarray:
        H, W = self.cfg.image_hw
        s = self.cfg.coarse_scale
        return cv2.resize(img, (int(round(W * s)), int(round(H * s))), interpolation=cv2.INTER_AREA)

    def crop_origin(self, uv: np.ndarray) -> np.ndarray:
        """(K, 2) integer top-left corners of the refine crops centred on ``uv`` (inside the
        image)."""
        H, W = self.cfg.image_hw
        S = self.cfg.crop_px
        o = np.round(np.asarray(uv) - (S - 1) / 2).astype(int)
        o[:, 0] = np.clip(o[:, 0], 0, W - S)
        o[:, 1] = np.clip(o[:, 1], 0, H - S)
        return o

    @torch.no_grad()
    def predict_batch(self, images) -> np.ndarray:
        """(B, K, 3): x, y (original pixels) and score in [0, 1] for each keypoint."""
        imgs = [np.asarray(i) for i in images]
        for i in imgs:
            self._check(i)
        K, S = self.cfg.n_keypoints, self.cfg.crop_px
        small = np.stack([self.downscale(i) for i in imgs])
        x = _to_tensor(small).to(self.device)
        logits = self._infer(self.coarse, x).cpu().numpy()  # (B, K, h, w)
        out = np.zeros((len(imgs), K, 3))
        if self.cfg.hole:
            for b in range(len(imgs)):
                cells, out[b, :, 2] = local_peak(logits[b])
                out[b, :, :2] = coarse_cell_to_px(self.cfg, cells)
            for _, net, crop, sc, rhos, head in self.hole_stages():
                out = self._refine_holes(imgs, out, net, crop, sc, rhos, head)
            return out
        crops, origins = [], []
        for b, img in enumerate(imgs):
            cells, score = local_peak(logits[b])
            uv0 = coarse_cell_to_px(self.cfg, cells)
            o = self.crop_origin(uv0)
            origins.append(o)
            crops += [img[y : y + S, x : x + S] for x, y in o]
            out[b, :, 2] = score
        x = _to_tensor(np.stack(crops)).to(self.device)
        r = self._infer(self.refine, x)  # (B*K, K, S, S)
        k_idx = torch.arange(len(crops)) % K
        own = r[torch.arange(len(crops)), k_idx]  # (B*K, S, S): keypoint k's map in crop k
        xy = local_soft_argmax(own).cpu().numpy()  # (B*K, 2)
        out[:, :, :2] = xy.reshape(len(imgs), K, 2) + np.concatenate(origins).reshape(-1, K, 2)
        return out

    @torch.no_grad()
    def _refine_holes(
        self,
        imgs: list[np.ndarray],
        out: np.ndarray,
        net: nn.Module,
        crop_px: int,
        sc: float,
        rhos,
        head: str,
    ) -> np.ndarray:
        """Hole-mode passes of ``net`` over ``out`` (B, K, 3) estimates, in place: each pass
        crops around every estimate with every confident estimate blanked out."""
        K = self.cfg.n_keypoints
        for rho in rhos:
            radii = self.hole_radii(rho)
            xs, origins = [], []
            for b, img in enumerate(imgs):
                keep = out[b, :, 2] >= 0.3
                for k in range(K):
                    sel = keep.copy()
                    sel[k] = True
                    x, o = hole_crop(img, out[b, k, :2], out[b, sel, :2], radii[sel], crop_px, sc)
                    xs.append(x)
                    origins.append(o)
            r = self._infer(net, torch.from_numpy(np.stack(xs)).to(self.device))
            own = r[torch.arange(len(xs)), torch.arange(len(xs)) % K]
            if head == "regress":  # offsets from the crop's centre cell
                xy = own.cpu().numpy() + xs[0].shape[-1] / 2 - 0.5
            else:
                xy = local_soft_argmax(own).cpu().numpy()
            uv = (xy + 0.5) / sc - 0.5 + np.array(origins)
            out[:, :, :2] = uv.reshape(len(imgs), K, 2)
        return out

    def predict(self, image: np.ndarray) -> np.ndarray:
        """(K, 3) x, y (original pixels), score for one (H, W, 3) uint8 RGB image."""
        return self.predict_batch([image])[0]

    def predict_all(self, images, batch: int = 16) -> np.ndarray:
        """:meth:`predict_batch` over any number of images, ``batch`` at a time."""
        return np.concatenate(
            [self.predict_batch(images[i : i + batch]) for i in range(0, len(images), batch)]
        )

    def frame_ms(self, images, n: int) -> np.ndarray:
        """(n,) wall time in ms of :meth:`predict` on ``n`` single frames (cycling through
        ``images``): the batch-1 latency, pre- and post-processing included."""
        times = []
        for i in range(n):
            t0 = time.perf_counter()
            self.predict(images[i % len(images)])
            times.append(1e3 * (time.perf_counter() - t0))
        return np.array(times)

    def save(self, path: str | Path) -> None:
        knn.save_checkpoint(
            path,
            {
                "config": asdict(self.cfg),
                "coarse": self.coarse.state_dict(),
                "refine": self.refine.state_dict(),
                "meta": self.meta,
                "wide": self.wide.state_dict() if self.wide else None,
            },
            timing=self.timing,
        )

    @classmethod
    def load(cls, path: str | Path, device: str = "auto", robot: str | None = None) -> Detector:
        """The detector saved at ``path``; with ``robot``, one trained for that robot.

        DetectorError names ``path`` when the file is missing, unreadable, another kind of
        checkpoint, a detector of another robot (when its meta records one) or its weights do
        not fit its config.
        """
        ck = knn.load_checkpoint(path, DetectorError, "detector checkpoint", kind="detector")
        knn.check_robot(path, ck.get("meta"), robot, DetectorError)
        try:
            c = {"down_kernel": 3, **ck["config"]}  # checkpoints older than the field
            c["image_hw"] = tuple(c["image_hw"])
            cfg = DetectorConfig(**c)
            d = cls.new(cfg)
            d.coarse.load_state_dict(ck["coarse"])
            d.refine.load_state_dict(ck["refine"])
            if d.wide is not None:
                d.wide.load_state_dict(ck["wide"])
        except (KeyError, TypeError, ValueError, RuntimeError) as e:
            raise DetectorError(
                f"detector checkpoint {path} does not fit its own config: {type(e).__name__}: {e}"
            ) from e
        out = cls(cfg, d.coarse, d.refine, ck.get("meta"), device, d.wide)
        out.timing = knn.load_timing(path)
        return out


PASSES = ("checkpoint", "no_wide", "coarse_only")


def coarse_only_trained(det: Detector) -> bool:
    """True when ``det`` was trained with ``refine_steps`` 0: only its coarse net learned."""
    return det.cfg.hole and (det.meta or {}).get("refine_steps_planned", 1) == 0


def apply_passes(det: Detector, passes: str = "checkpoint") -> Detector:
    """``det`` with the pass schedule ``passes``: ``"checkpoint"`` keeps the one it was saved
    with, ``"no_wide"`` skips a hole-mode detector's wide stage, ``"coarse_only"`` skips every
    context stage (the coarse net's estimate is the answer). The trained nets are shared."""
    if passes not in PASSES:
        raise DetectorError(f"detector passes {passes!r}: one of {PASSES}")
    if passes != "coarse_only" and coarse_only_trained(det):
        raise DetectorError(
            f"detector passes {passes!r} run its context nets, which were never trained "
            "(refine_steps 0: notebook 04 trains them only for the robots in refine_robots); "
            "read it with passes 'coarse_only'"
        )
    if passes == "no_wide" and det.wide is not None:
        return det.with_passes((), None)
    if passes == "coarse_only":
        if not det.cfg.hole:
            raise DetectorError(
                "detector passes 'coarse_only' need a hole-mode detector "
                "(a plain one always refines its crops)"
            )
        return det.with_passes((), ())
    return det


def load_with_passes(
    path: str | Path, passes: str = "checkpoint", device: str = "auto", robot: str | None = None
) -> Detector:
    """:meth:`Detector.load` (of ``robot``'s detector, when given) with the pass schedule
    ``passes`` (:func:`apply_passes`)."""
    return apply_passes(Detector.load(path, device, robot), passes)
