"""Perception of notebook 07's loops: the trained detector or projected truth plus noise,
the camera's sensor noise, per-move random streams, loop timing."""

from __future__ import annotations

import copy
import functools
import os

import numpy as np

from ..camera import Camera
from ..fileio import resolve

# ----------------------------------------------------------------------------- perception


class Perception:
    """Keypoints of a rendered frame: the trained detector, or projected truth plus noise.

    ``detector_path``: checkpoint of ``kpwork.detector.Detector`` (used when the file exists
    and the module imports); otherwise ``kind == "projected_noise"``: the true keypoints
    (K, 2) plus i.i.d. Gaussian noise of ``noise_px``. ``noise_px == 0`` without a detector
    gives ``kind == "ground_truth"``. ``why`` says which was used and why. ``passes``:
    ``"checkpoint"`` runs the detector's own pass schedule, ``"no_wide"`` skips a hole-mode
    detector's wide stage, ``"coarse_only"`` runs the coarse net alone.

    ``image_noise_dn``: the camera's sensor noise, i.i.d. Gaussian of this standard deviation
    (8-bit levels) added to every frame the detector reads, drawn from ``rng``. A rendered
    frame is otherwise the same at the same pose, and so is every detection of it: without
    the noise, frames averaged at rest are one frame, and runs repeated from one start are
    one run.

    ``robot``: the robot the detector must have been trained for, checked when it is loaded
    (``DetectorError`` naming the checkpoint when it records another); the studies that use
    a perception check it for their robot too (:meth:`require_robot`).
    """

    def __init__(
        self,
        detector_path: str | None,
        noise_px: float,
        min_score: float,
        rng: np.random.Generator,
        passes: str = "checkpoint",
        image_noise_dn: float = 0.0,
        robot: str | None = None,
    ) -> None:
        if not image_noise_dn >= 0.0:
            raise ValueError(f"image_noise_dn must be >= 0, got {image_noise_dn!r}")
        self.noise_px, self.min_score, self.rng = noise_px, min_score, rng
        self.image_noise_dn = float(image_noise_dn)
        self.detector = None
        path = resolve(detector_path) if detector_path else None
        if path is not None and path.exists():
            try:
                from .. import detector  # noqa: F401  (issue 5; absent on branches without it)
            except ImportError as err:
                self.why = f"checkpoint {path} exists but kpwork.detector is missing ({err})"
            else:
                self.detector = _load_detector(str(path), passes, robot)
                self.why = f"trained detector {path}, passes: {passes}"
        else:
            self.why = f"no detector checkpoint at {path}"
        if self.detector is not None:
            self.kind = "detector"
            if self.image_noise_dn > 0:
                self.why += f"; camera noise {self.image_noise_dn:g} DN per pixel"
        elif noise_px > 0:
            self.kind = "projected_noise"
            self.why += f"; true keypoints projected through the camera + {noise_px:g} px noise"
        else:
            self.kind = "ground_truth"
            self.why += "; true keypoints projected through the camera, no noise"
        # how to rebuild it in another process (the detector is loaded there, not pickled)
        self._recipe = (None if path is None else str(path), passes, robot)

    @property
    def needs_image(self) -> bool:
        return self.detector is not None

    def require_robot(self, robot: str, what: str = "") -> None:
        """Refuse a detector trained for another robot than ``robot`` (``DetectorError``
        naming the checkpoint, both robots and ``what`` the perception is for). A perception
        without a detector, or a checkpoint that records no robot, passes."""
        if self.detector is None:
            return
        from ..detector import DetectorError
        from ..torchkit import check_robot

        try:
            check_robot(
                self._recipe[0] or "the detector",
                getattr(self.detector, "meta", None),
                robot,
                DetectorError,
            )
        except DetectorError as e:
            raise DetectorError(f"{e}{f' ({what})' if what else ''}") from None

    def for_move(self, key: tuple[int, ...]) -> Perception:
        """The same perception with a random stream of its own for one move: spawned from
        the seed sequence of the generator it was made with and ``key`` (non-negative
        integers), whatever that generator has drawn since. A move's noise then depends on
        the seed and the key alone, not on the moves before it nor on which process runs it.
        The detector is shared."""
        out = copy.copy(self)
        out.rng = spawn_rng(self.rng, key)
        return out

    def __getstate__(self) -> dict:
        if self.detector is not None and self._recipe[0] is None:
            raise TypeError(
                "a perception whose detector was not loaded from a checkpoint "
                "cannot be pickled (a worker reloads the detector from its file)"
            )
        state = dict(self.__dict__)
        state["detector"] = None  # reloaded from its checkpoint by __setstate__
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if state.get("kind") == "detector":
            self.detector = _load_detector(*state["_recipe"])

    def frames(
        self, rgb: np.ndarray | None, uv_true: np.ndarray, n: int
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """``n`` readings of one frame, as ``n`` calls of the perception would give them
        (the same draws in the same order): with a detector, the ``n`` noisy copies of the
        frame go through it as one batch (``predict_batch``; the same numbers as one at a
        time, tests/test_stage_control_simulation.py)."""
        if self.detector is None or type(self).__call__ is not Perception.__call__:
            return [self(rgb, uv_true) for _ in range(n)]
        imgs = [
            add_sensor_noise(rgb, self.image_noise_dn, self.rng) if self.image_noise_dn > 0 else rgb
            for _ in range(n)
        ]
        out = np.asarray(self.detector.predict_batch(imgs))  # (n, K, 3)
        return [(o[:, :2].astype(float), o[:, 2] >= self.min_score) for o in out]

    def __call__(
        self, rgb: np.ndarray | None, uv_true: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(K, 2) keypoints (px) and (K,) visibility for one frame."""
        if self.detector is not None:
            if self.image_noise_dn > 0:
                rgb = add_sensor_noise(rgb, self.image_noise_dn, self.rng)
            out = np.asarray(self.detector.predict(rgb))  # (K, 3) x, y, score
            return out[:, :2].astype(float), out[:, 2] >= self.min_score
        uv = np.array(uv_true, dtype=float)
        if self.noise_px > 0:
            uv = uv + self.rng.normal(0.0, self.noise_px, uv.shape)
        return uv, np.isfinite(uv).all(axis=1)


def spawn_rng(rng: np.random.Generator, key: tuple[int, ...]) -> np.random.Generator:
    """A generator of its own for ``key`` (non-negative integers): the child of ``rng``'s seed
    sequence at ``key`` (``SeedSequence(entropy, spawn_key=...)``, as ``SeedSequence.spawn``
    makes them), whatever ``rng`` has drawn so far."""
    ss = rng.bit_generator.seed_seq
    return np.random.default_rng(
        np.random.SeedSequence(
            ss.entropy, spawn_key=tuple(ss.spawn_key) + tuple(int(k) for k in key)
        )
    )


def _load_detector(path: str, passes: str, robot: str | None = None):
    """A detector checkpoint (``robot``'s, when given), loaded once per process and file
    version (a perception unpickled in a worker loads it there; one checkpoint serves every
    perception)."""
    st = os.stat(path)
    return _load_detector_at(path, passes, robot, (st.st_mtime_ns, st.st_size))


@functools.lru_cache(maxsize=4)
def _load_detector_at(path: str, passes: str, robot: str | None, stamp: tuple):
    from ..detector import load_with_passes

    return load_with_passes(path, passes, robot=robot)


def add_sensor_noise(rgb: np.ndarray, sigma_dn: float, rng: np.random.Generator) -> np.ndarray:
    """An 8-bit frame plus i.i.d. Gaussian noise of ``sigma_dn`` levels, rounded and clipped.

    A pixel's rounded noise is an integer offset k with probability
    ``Phi((k + 1/2) / sigma) - Phi((k - 1/2) / sigma)``; it is drawn by table from one 16-bit
    uniform per pixel (each probability to 2^-16, :func:`_noise_table`), which is 4 times
    faster than rounding a float normal draw (3.8 against 14.6 ms a 640x480 frame): the noise
    was a quarter of a servo frame's time, more than the detector.
    """
    table = _noise_table(float(sigma_dn))
    u = np.frombuffer(rng.bytes(2 * np.size(rgb)), dtype="<u2")
    noisy = table[u].reshape(np.shape(rgb))
    noisy += np.asarray(rgb, dtype=np.uint8)
    np.clip(noisy, 0, 255, out=noisy)
    return noisy.astype(np.uint8)


@functools.lru_cache(maxsize=8)
def _noise_table(sigma_dn: float) -> np.ndarray:
    """(65536,) int16: the offset of each 16-bit uniform draw, so that offset k comes up with
    the probability of a N(0, sigma) draw rounding to k, to the nearest 2^-16 (the cumulative
    probabilities rounded; none is more than 2^-16 off, offsets beyond about 4.3 sigma, which
    a draw reaches once in 60,000, never come up)."""
    if not sigma_dn > 0:
        raise ValueError(f"sensor noise needs sigma_dn > 0, got {sigma_dn!r}")
    from scipy.special import ndtr

    k = np.arange(-int(np.ceil(8 * sigma_dn)) - 1, int(np.ceil(8 * sigma_dn)) + 2)
    ends = np.rint(ndtr((k + 0.5) / sigma_dn) * 65536).astype(np.int64)
    ends[-1] = 65536
    return np.repeat(k, np.diff(ends, prepend=0)).astype(np.int16)


class _Timer:
    def __init__(self) -> None:
        self.s, self.n = 0.0, 0

    @property
    def hz(self) -> float:
        return self.n / self.s if self.s > 0 else float("nan")


def T_cam_base(camera: Camera, spec) -> np.ndarray:
    """Robot base -> camera for a camera whose ``T_cam_world`` is set."""
    return camera.T_cam_world @ spec.T_world_base
