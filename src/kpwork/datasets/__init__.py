"""Paired synthetic datasets: generation, label files (seed-000 JSON, COCO keypoints), manifest.

A dataset is one folder per robot, ``<out_root>/<robot>/``::

    manifest.json            params, params hash, cameras, robot, per-image truth, checksums
    timing.json              how long the run that made it took (kept out of the manifest,
                             which is identical for identical params)
    <split>/coco.json        COCO keypoints of the split (one robot instance per image)
    <split>/markers/000000.png   robot with ArUco markers       (RGB)
    <split>/clean/000000.png     same configuration, no markers (RGB)
    <split>/mask/000000.png      inpainting mask (255 inside)
    <split>/labels/000000.json   seed-000 label file
    <split>/depth/000000.png     clean render's camera Z, uint16 in 0.1 mm (0 = background)
    <split>/seg/000000.png       clean render's segmentation: 0 background, 1 robot
    <split>/seg_markers/000000.png  marker render's: 0 background, 1 robot, 2 + k marker k
    unpaired/images/000000.png   marker-free render at a configuration of no labelled split:
                             its only file; its manifest entries hold id, split and files

With ``clutter`` on, every image has a random backdrop, floor and pybullet_data objects, all
kept where they cannot hide the robot (:mod:`kpwork.render.clutter`), defocus and noise, and
``test_plain`` holds the test configurations rendered again on the plain background with the
test images' light and no noise or defocus. Depth is the robot's alone.

Images are PNG (lossless: the clean image is the inpainting ground truth; seed 000 used JPEG).
Generation runs in worker processes (one pybullet client each) and writes into a hidden
``.<robot>.partial`` folder, one record per finished image, so an interrupted run resumes; the
folder is renamed into place only when complete.

The package's modules, one per section: ``config`` (:class:`GenConfig`, identity),
``configurations`` (the splits' robot configurations), ``image`` (one pair, in a worker),
``generation`` (:func:`generate`), ``reading`` (manifests, checks, images, sealed splits) and
``keypoints`` (the labelled keypoint sets notebook 04 trains and scores on); every name is
imported from here.
"""

from .config import (
    FORMAT_VERSION,
    SPLITS,
    DatasetError,
    GenConfig,
    _file_sha,
    dataset_identity,
    identity_hash,
)
from .configurations import (
    ConfigChecker,
    config_distance,
    sample_configurations,
)
from .generation import (
    Generated,
    benchmark,
    coco_dict,
    generate,
)
from .image import (
    merge_windows,
    random_light,
)
from .keypoints import (
    CONDITIONS,
    check_images,
    footprint_radius,
    image_dir,
    load_labelled,
    load_masks,
    load_truth,
    read_mask,
    truth_coco,
)
from .reading import (
    _SEALED,
    INPAINTED_METHODS,
    check_intact,
    check_unsealed,
    load_manifest,
    manifest_files,
    marker_table,
    marker_tables,
    read_gray,
    read_rgb,
    recording,
    seal,
    sealed,
    stamp_path,
    unpaired_paths,
    unseal,
    verify,
)

__all__ = [
    "recording",
    "unpaired_paths",
    "CONDITIONS",
    "check_images",
    "footprint_radius",
    "image_dir",
    "load_labelled",
    "load_masks",
    "load_truth",
    "read_mask",
    "truth_coco",
    "_file_sha",
    "_SEALED",
    "benchmark",
    "check_intact",
    "check_unsealed",
    "coco_dict",
    "ConfigChecker",
    "config_distance",
    "dataset_identity",
    "DatasetError",
    "FORMAT_VERSION",
    "GenConfig",
    "generate",
    "Generated",
    "identity_hash",
    "INPAINTED_METHODS",
    "load_manifest",
    "manifest_files",
    "marker_table",
    "marker_tables",
    "merge_windows",
    "random_light",
    "read_gray",
    "read_rgb",
    "sample_configurations",
    "seal",
    "sealed",
    "SPLITS",
    "stamp_path",
    "unseal",
    "verify",
]
