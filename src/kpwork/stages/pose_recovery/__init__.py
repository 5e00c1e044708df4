"""Studies of joint-angle recovery from keypoints (notebook 05): checks, noise sweeps, the
Cramér–Rao comparison, occlusions, trajectories with the seed's filter, solve time.

Keypoints are the true marker centres projected by the *true* camera plus seeded Gaussian
pixel noise; the solver sees either the same camera (to measure the estimator alone) or the
calibrated one (the pipeline as deployed). Angles are radians inside; the tables this module
returns carry degrees in columns named ``*_deg`` (the report edge).

A package split along its sections to keep each file under 600 lines: :mod:`.studies` and
:mod:`.sections`."""

from .sections import (  # noqa: F401
    TABLES_4_2_TO_4_5,
    check_stage_params,
    image_keypoints_study,
    latency_beside_thesis,
    stage_metrics,
    trajectory_metrics,
)
from .studies import (  # noqa: F401
    _SQRT_2_PI,
    METHODS,
    Tracked,
    cold_start_study,
    delivered,
    fk_check,
    jacobian_check,
    mae_over_crlb,
    mae_table,
    noise_study,
    occlusion_study,
    placement_study,
    plot_tracking,
    sample_in_view,
    solve,
    track,
    tracking_table,
    wrap,
)
