"""Notebook 08's glue: the cell and its cameras from params, their board calibration, the
training and test renders, the 2D scores, the triangulation studies and the safety monitor.

Honesty notes. Person boxes come from each render's segmentation, and the person a box belongs
to is known in every camera: they stand in for a person detector and a cross-view association
(COCO's ground-truth-box protocol); everything after the box (keypoints, 3D, distances) is
estimated. The cameras used for 3D are the calibrated ones, never the true ones.

A package split along its sections to keep each file under 600 lines: :mod:`.rig` and
:mod:`.safety`."""

from .rig import (  # noqa: F401
    _SEGMENT,
    METHODS,
    _coco,
    by_crowding,
    calibrate_rig,
    camera_at,
    choose_robust,
    detect,
    mpjpe_table,
    noise_table,
    occluded_mpjpe,
    people_3d,
    per_camera,
    per_keypoint,
    records,
    render_sets,
    scores_2d,
    setup,
    stack_people,
    train_cameras,
    train_detector,
    triangulate,
    triangulate_all,
)
from .safety import (  # noqa: F401
    _skeleton,
    cpu_seconds,
    estimate_people,
    fig_cell,
    fig_detections,
    fig_distances,
    fig_mpjpe,
    fig_skeleton_3d,
    monitor_radii,
    pipeline_fps,
    plan_approaches,
    reprojected_2d,
    run_approaches,
    start_renders,
    z_d_validation,
)
