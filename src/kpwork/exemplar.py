"""Exemplar inpainting: fill a marker's mask from the clean renders of the training
configurations whose surroundings of the same marker look most alike, warped into place.

A marker is a fiducial as well as an occluder. Its detected corners fix the plane of the
part it sits on, so in the marker's own frame (the homography from its corners to a square)
that part looks about the same in every configuration; what changes is the light, the
neighbouring links and where the background shows. The paired dataset holds, for every
training configuration, the clean render of what each marker covers. :class:`ExemplarBank`
keeps those renders. For a mask to fill it compares the unmasked ring around each marker,
in that marker's frame, with every training marker of the same id (after a per-channel gain
and offset, fitted in closed form), and pastes the mean of the ``k`` best, warped by the
homography between the two markers' corners and corrected by their gains.

Written here: this is patch retrieval in a frame the markers define, with the least-squares
sums of every bank entry taken at once over the ring's pixels; no inpainting library does
it. It is numpy and OpenCV's warps. A training image never reads its own configuration's
render (``exclude``), so a fill of the training split is leave-one-out.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

_MID = 128.0
# the bank's settings wherever the workbook builds one (stages.inpainting.exemplar_bank); an
# inpainted dataset's identity names them, since they shape every exemplar a net reads
SETTINGS = {"side_px": 8, "ring_px": 4, "k": 4}


class ExemplarError(ValueError):
    """Bad input to the exemplar bank (no entries, bad shapes, bad parameters)."""


class ExemplarBank:
    """Training markers of each id seen in their own frames, with the clean renders behind them.

    side_px : the marker's side in the ranking frame (pixels); the frame is
        ``3.5 x side_px`` a side, centred on the marker.
    ring_px : width (ranking-frame pixels) of the unmasked ring compared around the mask.
    k : how many of the best-matching exemplars are averaged.
    workers : threads that fill an image's markers at once (1 in the dataset workers, which
        are processes of their own; every core where one process inpaints alone).
    """

    def __init__(
        self,
        side_px: int = SETTINGS["side_px"],
        ring_px: int = SETTINGS["ring_px"],
        k: int = SETTINGS["k"],
        workers: int = 1,
    ) -> None:
        if side_px < 2 or ring_px < 1 or k < 1:
            raise ExemplarError(
                f"side_px {side_px}, ring_px {ring_px}, k {k}: side_px must be "
                ">= 2, ring_px and k >= 1"
            )
        self.side, self.ring, self.k = int(side_px), int(ring_px), int(k)
        self.canvas = int(round(3.5 * self.side))
        self._square = (
            np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float32) * self.side / 2
            + self.canvas / 2
        ).astype(np.float32)
        self.images: list[np.ndarray] = []
        self.keys: list = []  # the configuration of each image (what ``exclude`` names)
        self._entries: dict[int, dict] = {}
        self._ready = False
        self.workers = max(1, int(workers))
        self._pool: ThreadPoolExecutor | None = None

    # ------------------------------------------------------------------ building
    def _to_frame(self, img: np.ndarray, corners: np.ndarray, flags=cv2.INTER_LINEAR):
        H = cv2.getPerspectiveTransform(corners, self._square)
        return cv2.warpPerspective(
            img, H, (self.canvas, self.canvas), flags=flags, borderMode=cv2.BORDER_REPLICATE
        )

    def add(self, clean: np.ndarray, markers, key=None) -> None:
        """One training configuration: its clean render (H, W, 3) uint8 and its detected
        markers, [(id, (4, 2) corners px)], the ones its inpainting mask was made from.
        ``key`` names the configuration for :meth:`fill`'s ``exclude`` (default: its index)."""
        clean = np.asarray(clean)
        if clean.ndim != 3 or clean.shape[2] != 3 or clean.dtype != np.uint8:
            raise ExemplarError(
                f"clean render must be (H, W, 3) uint8, got {clean.shape} {clean.dtype}"
            )
        n = len(self.images)
        self.images.append(clean)
        self.keys.append(n if key is None else key)
        for mid, c in markers:
            c = _corners(c)
            e = self._entries.setdefault(int(mid), {"img": [], "corners": [], "frame": []})
            e["img"].append(n)
            e["corners"].append(c)
            e["frame"].append(self._to_frame(clean, c))
        self._ready = False

    def _finish(self) -> None:
        if self._ready:
            return
        for e in self._entries.values():
            f = np.stack(e["frame"]).astype(np.float32)  # (n, S, S, 3)
            # (P, n, 3): a ring's pixels are whole rows, gathered as fast as memory copies them.
            # About mid-grey, so that the float32 sums of squares below keep their precision.
            e["XT"] = np.ascontiguousarray(f.reshape(len(f), -1, 3).transpose(1, 0, 2)) - _MID
            e["img_a"] = np.asarray(e["img"])
            e["corners_a"] = np.stack(e["corners"])
            e["key_a"] = np.array([self.keys[i] for i in e["img"]])
        self._ready = True

    @property
    def ids(self) -> list[int]:
        return sorted(self._entries)

    def __len__(self) -> int:
        """The number of training markers held."""
        return sum(len(e["img"]) for e in self._entries.values())

    # ------------------------------------------------------------------ filling
    def rank(self, image: np.ndarray, mask: np.ndarray, marker_id: int, corners, exclude=None):
        """The best exemplars for one marker of ``image`` (masked by ``mask``): (entry
        indices (k,), per-channel gains (k, 3) and offsets (k, 3) that map each exemplar's
        ring onto the image's, ring RMS errors (k,) in grey levels), best first."""
        self._finish()
        e = self._entries.get(int(marker_id))
        if e is None:
            raise ExemplarError(
                f"no training marker of id {marker_id} in the bank (ids {self.ids})"
            )
        c = _corners(corners)
        q = self._to_frame(image, c).astype(np.float32)  # (S, S, 3)
        m = self._to_frame(np.asarray(mask, np.uint8) * 255, c, cv2.INTER_NEAREST) > 0
        ring = cv2.dilate(m.astype(np.uint8), np.ones((2 * self.ring + 1,) * 2, np.uint8)) > 0
        idx = np.flatnonzero(ring & ~m)  # the ring's pixels in the frame
        N = float(len(idx))
        if N < 8:
            raise ExemplarError(
                f"marker {marker_id}: only {N:.0f} unmasked ring pixels to "
                "compare (the mask covers its surroundings)"
            )
        Y = q.reshape(-1, 3).T[:, idx] - _MID  # (3, R)
        X = np.ascontiguousarray(e["XT"][idx].transpose(1, 2, 0))  # (n, 3, R)
        # closed-form least squares of Y ~ a X + b per entry and channel, over the ring
        Sx, Sxx = X.sum(-1), np.einsum("ncr,ncr->nc", X, X)  # (n, 3)
        Sxy = np.einsum("ncr,cr->nc", X, Y)
        Sy, Syy = Y.sum(-1), (Y**2).sum(-1)  # (3,)
        var_x = np.maximum(Sxx - Sx**2 / N, 1e-3)
        a = np.clip((Sxy - Sx * Sy / N) / var_x, 0.5, 2.0)  # a flat ring fits any gain
        b = (Sy - a * Sx) / N
        sse = Syy - 2 * a * Sxy - 2 * b * Sy + a**2 * Sxx + 2 * a * b * Sx + N * b**2
        err = sse.sum(1) / (3 * N)
        b = b + _MID * (1 - a)  # the offset of the images themselves, not of their shift
        if exclude is not None:
            err = np.where(e["key_a"] == exclude, np.inf, err)
        k = min(self.k, int(np.isfinite(err).sum()))
        if k == 0:
            raise ExemplarError(f"marker {marker_id}: no exemplar left after excluding {exclude!r}")
        best = np.argsort(err, kind="stable")[:k]
        return best, a[best], b[best], np.sqrt(np.maximum(err[best], 0.0))

    def fill(
        self, image: np.ndarray, mask: np.ndarray, markers, exclude=None, covered: bool = False
    ):
        """``image`` (H, W, 3) uint8 with each marker's share of ``mask`` (H, W) replaced
        by its exemplars, and the rest as it was; a masked pixel belongs to the nearest
        marker's centre. ``markers``: [(id, (4, 2) corners px)], the detections the mask was
        made from; ``exclude``: a configuration key (:meth:`add`) never to read from. A
        marker whose id the bank lacks (or holds only under ``exclude``) keeps its pixels;
        with ``covered`` also returns the (H, W) bool of the pixels filled."""
        image = np.asarray(image)
        mask = np.asarray(mask, bool)
        if (
            image.ndim != 3
            or image.shape[2] != 3
            or image.dtype != np.uint8
            or image.shape[:2] != mask.shape
        ):
            raise ExemplarError(
                f"image {image.shape} {image.dtype} and mask {mask.shape} "
                "must be (H, W, 3) uint8 and (H, W)"
            )
        out = image.copy()
        done = np.zeros(mask.shape, bool)
        ms = [(int(i), _corners(c)) for i, c in markers]
        if ms and mask.any():
            self._finish()
            owner, yy, xx = _owners(mask, ms)
            jobs = []
            for j, (mid, c) in enumerate(ms):
                sel = owner == j
                e = self._entries.get(mid)
                if (
                    not sel.any()
                    or e is None
                    or (exclude is not None and (e["key_a"] != exclude).sum() == 0)
                ):
                    continue
                jobs.append((mid, c, yy[sel], xx[sel]))

            def one(job):
                mid, c, py, px = job
                best, a, b, _ = self.rank(image, mask, mid, c, exclude)
                return self._paste(self._entries[mid], best, a, b, c, py, px)

            if self.workers > 1 and len(jobs) > 1:  # numpy and OpenCV release the GIL
                if self._pool is None:
                    self._pool = ThreadPoolExecutor(
                        self.workers, thread_name_prefix="kpwork-exemplar"
                    )
                fills = list(self._pool.map(one, jobs))
            else:
                fills = [one(j) for j in jobs]
            for (_, _, py, px), f in zip(jobs, fills, strict=True):
                out[py, px] = f
                done[py, px] = True
        return (out, done) if covered else out

    def _paste(self, e, best, a, b, c, py, px) -> np.ndarray:
        """The mean of the exemplars ``best`` of entry ``e``, warped onto the pixels (py, px)
        by the homography from their corners to ``c`` and gain-corrected: (n, 3) uint8."""
        x0, y0 = int(px.min()), int(py.min())
        size = (int(px.max()) + 1 - x0, int(py.max()) + 1 - y0)
        T = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1]], float)
        acc = np.zeros((size[1], size[0], 3), np.float32)
        for i, g, o in zip(best, a, b, strict=True):
            Hm = cv2.getPerspectiveTransform(e["corners_a"][i], c)
            wp = cv2.warpPerspective(
                self.images[e["img_a"][i]],
                T @ Hm,
                size,
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )
            acc += wp.astype(np.float32) * g + o
        acc /= len(best)
        return np.clip(np.rint(acc[py - y0, px - x0]), 0, 255).astype(np.uint8)


def _corners(c) -> np.ndarray:
    c = np.asarray(c, np.float32)
    if c.shape != (4, 2) or not np.isfinite(c).all():
        raise ExemplarError(f"marker corners must be (4, 2) finite pixels, got {c.shape}")
    d1, d2 = c[2] - c[0], c[3] - c[1]
    if abs(float(d1[0] * d2[1] - d1[1] * d2[0])) < 1e-6:
        raise ExemplarError(f"degenerate marker corners {c.tolist()}")
    return c


def _owners(mask: np.ndarray, ms):
    """Each masked pixel's nearest marker centre (an index into ``ms``), with the pixels'
    rows and columns."""
    yy, xx = np.nonzero(mask)
    cent = np.array([c.mean(0) for _, c in ms])  # (M, 2)
    d = (xx[:, None] - cent[None, :, 0]) ** 2 + (yy[:, None] - cent[None, :, 1]) ** 2
    return np.argmin(d, 1), yy, xx
