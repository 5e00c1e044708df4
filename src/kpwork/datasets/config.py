"""What a dataset is made from: the splits, :class:`GenConfig`, and the identity (params, cameras,
robot) whose hash names a dataset in its manifest."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..camera import Camera
from ..robots import RobotSpec

# labelled splits first; "unpaired" holds marker-free renders at other configurations with
# nothing else (no labels, corners, angles or masks: what a real rig photographs without
# markers), "test_plain" the test configurations on the uniform background. Appended, so the
# older splits keep their random streams (_SPLIT_CODE)
SPLITS = ("train", "val", "test", "eval", "trajectory", "unpaired", "test_plain")
_SPLIT_CODE = {s: i for i, s in enumerate(SPLITS)}
FORMAT_VERSION = 1


class DatasetError(ValueError):
    """A dataset request that cannot be honoured (params mismatch, bad split, missing files)."""


@dataclass(frozen=True)
class GenConfig:
    """Everything that defines a dataset's content (its hash names the dataset's params).

    splits : images per split; ``eval`` configurations are spread over the workspace by
        farthest-point sampling, ``trajectory`` is one continuous motion, the others random.
    label_supersample : each marker found on the 1x image is re-detected on a window of the
        same scene rendered at this odd factor (anti-aliased, as a real camera integrates
        light over a pixel); 1 keeps the 1x corners.
    """

    # the switches of features a study turns on in its params, off by default here (the
    # params' config binding test accepts these defaults; kpwork.params.build)
    NEUTRAL: ClassVar[dict] = {
        "image_noise_std": 0.0,
        "clutter": False,
        "blur_sigma_px": 0.0,
        "mask_grow_px": 0,
    }

    robot: str
    splits: dict
    seed: int = 0
    label_supersample: int = 3
    mask_scale: float = 1.5
    bb_size_px: float = 40.0
    image_noise_std: float = 0.0
    randomize_light: bool = True
    randomize_background: bool = False
    background_rgb: tuple = (96, 104, 112)
    min_side_px: float = 15.0
    max_normal_deg: float = 60.0
    min_visible_frac: float = 0.999
    margin_px: float = 12.0
    trajectory_waypoints: int = 6
    # appended fields; at these values (the features off) they are left out of the identity,
    # so a dataset made before they existed keeps its hash (_NEUTRAL)
    clutter: bool = False
    blur_sigma_px: float = 0.0
    mask_grow_px: int = 0
    unpaired_min_dist_rad: float = 0.05

    def __post_init__(self) -> None:
        bad = [s for s in self.splits if s not in SPLITS]
        if bad:
            raise DatasetError(f"unknown split {bad[0]!r}; splits are {SPLITS}")
        for s, n in self.splits.items():
            if not isinstance(n, int) or n < 0:
                raise DatasetError(f"split {s!r}: image count must be an integer >= 0, got {n!r}")
        if self.label_supersample < 1 or self.label_supersample % 2 == 0:
            raise DatasetError(
                f"label_supersample must be odd and >= 1, got {self.label_supersample}"
            )
        if "test_plain" in self.splits:
            raise DatasetError(
                "split 'test_plain' is not asked for: it is the test split's configurations "
                "rendered again without clutter, made whenever clutter is on"
            )
        if self.blur_sigma_px < 0 or self.mask_grow_px < 0 or self.unpaired_min_dist_rad < 0:
            raise DatasetError(
                "blur_sigma_px, mask_grow_px and unpaired_min_dist_rad must be >= 0, got "
                f"{self.blur_sigma_px}, {self.mask_grow_px}, {self.unpaired_min_dist_rad}"
            )

    def made_splits(self) -> dict[str, int]:
        """Images per split as made: ``splits`` and, with clutter on, ``test_plain`` (as
        many as ``test``)."""
        out = dict(self.splits)
        if self.clutter:
            out["test_plain"] = int(self.splits.get("test", 0))
        return out


# the appended GenConfig fields at the value that leaves a dataset as it was before them; the
# unpaired threshold is left out while there is no unpaired split
_NEUTRAL = {"clutter": False, "blur_sigma_px": 0.0, "mask_grow_px": 0}


def _config_identity(cfg: GenConfig) -> dict:
    d = asdict(cfg)
    for k, v in _NEUTRAL.items():
        if d[k] == v:
            del d[k]
    if not cfg.splits.get("unpaired"):
        del d["unpaired_min_dist_rad"]
        d["splits"].pop("unpaired", None)
    return d


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _file_sha(path: Path) -> str:
    return _sha256(Path(path).read_bytes())


def dataset_identity(spec: RobotSpec, cfg: GenConfig, cam_true: Camera, cam_cal: Camera) -> dict:
    """The dict whose hash identifies a dataset: config, robot files, markers, cameras
    (in its JSON form, so that it compares equal to a manifest's copy)."""
    return json.loads(
        json.dumps(
            {
                "format": FORMAT_VERSION,
                "config": _config_identity(cfg),
                "robot": {
                    "name": spec.name,
                    "urdf_sha256": _file_sha(spec.urdf),
                    "render_overhead_px": spec.render_overhead_px,
                    "active_joints": list(spec.active_joints),
                    "held": spec.held,
                    "sample_range": spec.sample_range.tolist(),
                    "T_world_base": np.round(spec.T_world_base, 12).tolist(),
                    "markers": [
                        {
                            "name": m.name,
                            "link": m.link,
                            "id": m.aruco_id,
                            "side_m": m.side_m,
                            "border_cells": m.border_cells,
                            "T_link_marker": np.round(m.T_link_marker, 12).tolist(),
                        }
                        for m in spec.markers
                    ],
                },
                "camera_true": cam_true.to_dict(),
                "camera": cam_cal.to_dict(),
            }
        )
    )


def identity_hash(identity: dict) -> str:
    return _sha256(json.dumps(identity, sort_keys=True).encode())[:16]
