"""The three closed loops of notebook 07, simulated with rendered frames in the loop.

* :func:`vs_run`: uncalibrated IBVS of the planar Panda (seed 000): render -> perception ->
  online Jacobian (:mod:`kpwork.control`) -> joint velocities through a first-order joint
  servo.
* :func:`pid_run`: the excavator's joint PID (seed 002 ch. 5): PWM -> saturation, deadband,
  backlash -> joint angles; render -> perception -> ``kpwork.pose.joint_angles`` delivered
  ``latency_s`` later -> Butterworth (eq. 5.2) -> PID + Algorithm 2, or the Smith predictor.
* :func:`dock_run`: a differential-drive base docking on seed 004's board with the polar
  controller, its pose from the recommended PnP estimator on the twelve logo corners of each
  rendered frame, or from the paper's box-corner pipeline; odometry bridges vision frames.

Perception is pluggable (:class:`Perception`): the trained detector when its checkpoint exists,
otherwise the true keypoints projected through the camera plus Gaussian pixel noise.
"""

from ..render import Frame
from .dock import (
    DockConfig,
    DockRun,
    dock_run,
    dock_segmentation,
    dock_starts,
    estimate_docking,
    lateral_sd_m,
    quad_corners,
)
from .perception import (
    Perception,
    T_cam_base,
    _load_detector,
    _noise_table,
    _Timer,
    add_sensor_noise,
    spawn_rng,
)
from .pid import PIDConfig, PIDRun, ambiguous_joints, end_effector, pid_run
from .servo import VSConfig, VSRun, tune_gain, vs_run, vs_targets

__all__ = [
    "DockConfig",
    "DockRun",
    "Frame",
    "PIDConfig",
    "ambiguous_joints",
    "PIDRun",
    "Perception",
    "T_cam_base",
    "VSConfig",
    "VSRun",
    "add_sensor_noise",
    "dock_run",
    "dock_segmentation",
    "dock_starts",
    "end_effector",
    "estimate_docking",
    "lateral_sd_m",
    "pid_run",
    "quad_corners",
    "spawn_rng",
    "tune_gain",
    "vs_run",
    "vs_targets",
    "_Timer",
    "_load_detector",
    "_noise_table",
]
