# Parameters of notebook 07_control_simulation (types and rules: README.md beside this file).
seed: {type: int, min: 0, doc: "seed of every random draw in the stage"}
calibration_dir: {type: path, doc: "stage 01 output: camera.json (calibrated) and camera_true.json"}
detector_panda_path: {type: path, doc: "trained Panda keypoint detector (issue 5); projected truth + noise when missing"}
detector_panda_prior_path: {type: path, doc: "the prior method's Panda detector for seed 000 Table I (notebook 04's clean condition: labels by calibration and kinematics); projected truth + noise when missing"}
detector_excavator_path: {type: path, doc: "trained excavator keypoint detector; projected truth + noise when missing"}
detector_min_score: {type: float, min: 0.0, max: 1.0, doc: "visual servoing: Panda detector keypoints below this score count as not seen"}
detector_passes: {type: str, choices: [checkpoint, no_wide, coarse_only], doc: "hole-mode pass schedule: the checkpoint's, without the wide stage, or the coarse net alone (notebook 04's pass ablation)"}
camera_noise_dn: {type: float, min: 0.0, max: 50.0, doc: "sensor noise (8-bit levels, Gaussian sd) added to every frame a detector reads"}
render_frames: {type: bool, doc: "render every frame of the perception-fed loops (the detector needs them; loop_hz counts them)"}
workers: {type: int, min: 1, max: 64, doc: "processes that run the loops' moves (each move seeded by its own key: the figures do not depend on it)"}
margin_px: {type: float, min: 0.0, max: 200.0, doc: "configurations keep every keypoint this far inside the image"}
vs_targets: {type: int, min: 1, max: 1000, doc: "servoing targets (seed 000: 20)"}
vs_offset_rad: {type: float, min: 0.05, max: 2.0, doc: "start configuration within this of the reference, per joint"}
vs_noise_px: {type: float, min: 0.0, max: 20.0, doc: "keypoint noise of the fallback perception (seed 000: 2.19 px mean error)"}
vs_rate_hz: {type: float, min: 1.0, max: 200.0, config: control_sim.servo.VSConfig.rate_hz, doc: "camera frames (control steps) per second"}
vs_horizon_s: {type: float, min: 1.0, max: 300.0, config: control_sim.servo.VSConfig.horizon_s, doc: "servoing time per target"}
vs_dq_max_rad_s: {type: float, min: 0.01, max: 5.0, config: control_sim.servo.VSConfig.dq_max, doc: "joint speed limit"}
vs_joint_tau_s: {type: float, min: 0.001, max: 5.0, config: control_sim.servo.VSConfig.joint_tau_s, doc: "time constant of the joint velocity servo"}
vs_explore_rad: {type: float, min: 0.001, max: 0.5, config: control_sim.servo.VSConfig.explore_rad, doc: "exploratory motion per joint for the initial Jacobian"}
vs_update_step_rad: {type: float, min: 0.0, max: 1.0, config: control_sim.servo.VSConfig.update_step_rad, doc: "joint motion over which each Jacobian secant is taken"}
vs_estimator: {type: str, choices: [broyden, rls], config: control_sim.servo.VSConfig.estimator, doc: "online Jacobian estimator of the main runs"}
vs_forgetting: {type: float, min: 0.5, max: 1.0, config: control_sim.servo.VSConfig.forgetting, doc: "RLS forgetting factor"}
vs_gain_ladder: {type: float_list, min: 0.01, max: 20.0, doc: "gains tried by the tuning rule (lowest rise time, overshoot <= vs_max_overshoot_pct)"}
vs_max_overshoot_pct: {type: float, min: 0.0, max: 100.0, doc: "seed 000's tuning bound (5 %)"}
vs_tune_targets: {type: int, min: 1, max: 100, doc: "targets the gain is tuned on (ground-truth features, separate draws)"}
vs_rest_frames: {type: int, min: 1, max: 100, config: control_sim.servo.VSConfig.rest_frames, doc: "frames averaged while the robot rests (reference, start, explorations)"}
vs_success_px: {type: float, min: 0.1, max: 50.0, config: control_sim.servo.VSConfig.success_px, doc: "success: RMS true feature error over the last second below this"}
vs_repeats: {type: int, min: 2, max: 100, doc: "repeatability runs of one target (seed 000 Table II: 5)"}
pid_targets: {type: int, min: 1, max: 1000, doc: "held-out excavator point-to-point moves, drawn after the motor is frozen, each run under both readings of the gains and by the latency-aware variant (seed 002: more than 20; issue 34: at least 40)"}
pid_offset_rad: {type: float, min: 0.05, max: 2.0, doc: "start within this of the reference, per joint"}
pid_noise_px: {type: float, min: 0.0, max: 20.0, doc: "keypoint noise of the fallback perception"}
pid_min_score: {type: float, min: 0.0, max: 1.0, doc: "excavator PID: detector keypoints below this score are left out of the joint-angle solve"}
pid_error_model_frames: {type: int, min: 0, max: 2000, doc: "excavator PID: rendered frames of their own draw (seed + 2) on which the perception's errors along and across each link are measured; the joint solve weights keypoints by them (pose.LinkErrorModel). 0: unweighted"}
pid_latency_s: {type: float, min: 0.0, max: 10.0, config: control_sim.pid.PIDConfig.latency_s, doc: "vision latency (seed 002: about 1.33 s)"}
pid_fs_hz: {type: float, min: 0.5, max: 100.0, config: control_sim.pid.PIDConfig.fs_hz, doc: "estimates and controller ticks per second (eq. 5.2 designed at 5 Hz)"}
pid_horizon_s: {type: float, min: 2.0, max: 600.0, config: control_sim.pid.PIDConfig.horizon_s, doc: "time per move"}
pid_limit_margin_rad: {type: float, min: 0.0, max: 10.0, config: control_sim.pid.PIDConfig.limit_margin_rad, doc: "a tracking solve beyond the joint limits by more than this is refused: solved again without its worst keypoint, else the last estimate is kept (pose.track_joint_angles)"}
pid_stale_stop_s: {type: float, min: 0.0, max: 100.0, config: control_sim.pid.PIDConfig.stale_stop_s, doc: "both PID variants send zero PWM once this long of delivered estimates came from frames with no fresh solve (a stale estimate must not drive the robot); 0: off, the thesis's loop"}
pid_kp: {type: float_list, min: 0.0, max: 10000.0, length: 4, doc: "PWM per pid_gain_unit of error, per joint (seed 002: 180)"}
pid_ki: {type: float_list, min: 0.0, max: 10000.0, length: 4, doc: "PWM/(rad s) per joint (seed 002: 0.5, 0.5, 0.5, 0.8)"}
pid_kd: {type: float_list, min: 0.0, max: 10000.0, length: 4, doc: "PWM s/rad per joint (seed 002: 2)"}
pid_gain_unit: {type: str, choices: [deg, rad], config: control_sim.pid.PIDConfig.gain_unit, doc: "unit of the error seed 002's gains act on (deg: our reading of ch. 5, see notebook 07)"}
pid_pwm_limit: {type: float, min: 1.0, max: 255.0, config: control_sim.pid.PIDConfig.pwm_limit, doc: "PID output limit (seed 002: 200)"}
pid_tol_rad: {type: float, min: 0.0, max: 0.5, config: control_sim.pid.PIDConfig.tol_rad, doc: "Algorithm 2's stop tolerance (0.05 rad)"}
filter_order: {type: int, min: 1, max: 8, config: control_sim.pid.PIDConfig.filter_order, doc: "Butterworth order (eq. 5.2: 2)"}
filter_cutoff_hz: {type: float, min: 0.01, max: 50.0, config: control_sim.pid.PIDConfig.filter_cutoff_hz, doc: "Butterworth cutoff (eq. 5.2: 0.7 Hz)"}
motor_rate_per_pwm: {type: float, min: 1.0e-5, max: 1.0, config: control_sim.pid.PIDConfig.motor_rate_per_pwm, doc: "plant: joint rate (rad/s) per PWM above the deadband, frozen from motor_rate_source"}
motor_rate_source: {type: str, choices: [urdf_velocity, assumed], doc: "the evidence motor_rate_per_pwm comes from: urdf_velocity (seed 002 Appendix A, 0.4 rad/s at full drive, PWM 255; the param must equal it) or assumed (any value)"}
motor_deadband_pwm: {type: float, min: 0.0, max: 200.0, config: control_sim.pid.PIDConfig.motor_deadband_pwm, doc: "plant: PWM below which a motor does not move (seed 002: below 50)"}
backlash_rad: {type: float, min: 0.0, max: 0.5, config: control_sim.pid.PIDConfig.backlash_rad, doc: "plant: play between motor and joint (our assumption)"}
model_rate_rel_err: {type: float, min: -0.9, max: 2.0, config: control_sim.pid.PIDConfig.model_rate_rel_err, doc: "Smith predictor: relative error of its motor gain"}
la_tol_rad: {type: float, min: 0.0, max: 0.5, config: control_sim.pid.PIDConfig.la_tol_rad, doc: "latency-aware variant's stop tolerance"}
la_deadband_pwm: {type: float, min: 0.0, max: 200.0, config: control_sim.pid.PIDConfig.la_deadband_pwm, doc: "latency-aware variant: deadband it inverts (its belief)"}
la_resume_rad: {type: float, min: 0.0, max: 0.5, config: control_sim.pid.PIDConfig.la_resume_rad, doc: "latency-aware variant: a held joint is corrected (open loop, by its mean error) when that mean over la_resume_window_s, from estimates made after the stop, exceeds this"}
la_resume_z: {type: float, min: 0.0, max: 10.0, config: control_sim.pid.PIDConfig.la_resume_z, doc: "latency-aware variant: a held joint is corrected only when its mean error also exceeds this many standard deviations of its estimate (the error model's covariance); 0: off"}
la_abandon_past: {type: bool, config: control_sim.pid.PIDConfig.la_abandon_past, doc: "latency-aware variant: a correction (open loop on the motor model) is abandoned, the joint held and judged again, once the Smith-predictor estimate on frames taken after it began puts the joint past the reference by more than the correction gate"}
la_dead_reckon: {type: bool, config: control_sim.pid.PIDConfig.la_dead_reckon, doc: "latency-aware variant: a joint the frame's visible keypoints leave without redundancy (two mirror IK branches of equal residual, e.g. the stick's keypoint missed) takes no estimate from that frame; its last estimate is advanced by the motor model instead (control_sim.pid.ambiguous_joints)"}
la_resume_window_s: {type: float, min: 0.0, max: 30.0, config: control_sim.pid.PIDConfig.la_resume_window_s, doc: "latency-aware variant: window of the correction test"}
la_filter_cutoff_hz: {type: float, min: 0.0, max: 100.0, config: control_sim.pid.PIDConfig.la_filter_cutoff_hz, doc: "latency-aware variant: its own Butterworth cutoff (the Smith predictor compensates the filter's delay); 0 keeps filter_cutoff_hz"}
la_gain_unit: {type: str, choices: [deg, rad], doc: "the latency-aware variant's reading of the gains (ours: chosen on moves of their own, not the held-out draw)"}
pid_motor_rate_sweep: {type: float_list, min: 1.0e-5, max: 1.0, doc: "motor rates (rad/s per PWM) of the sensitivity table"}
pid_sweep_targets: {type: int, min: 0, max: 1000, doc: "held-out moves the sensitivity table reruns at each rate (the first ones; projected keypoints, nothing rendered)"}
pid_success_ee_cm: {type: float, min: 0.01, max: 100.0, config: control_sim.pid.PIDConfig.success_ee_cm, doc: "success: final end-effector error at most this"}
pid_stationary_deg: {type: float, min: 0.0, max: 90.0, config: control_sim.pid.PIDConfig.stationary_deg, doc: "success: every joint moves less than this over the last pid_hold_s"}
pid_hold_s: {type: float, min: 0.1, max: 100.0, config: control_sim.pid.PIDConfig.hold_s, doc: "window of the stationarity test"}
dock_starts: {type: int, min: 1, max: 1000, doc: "docking start poses (issue: 10)"}
dock_range_min_m: {type: float, min: 0.3, max: 5.0, le: dock_range_max_m, doc: "nearest start range"}
dock_range_max_m: {type: float, min: 0.3, max: 5.0, doc: "farthest start range"}
dock_lateral_frac: {type: float, min: 0.0, max: 1.0, doc: "start lateral offset up to this fraction of the range"}
dock_yaw_jitter_deg: {type: float, min: 0.0, max: 45.0, doc: "start yaw: facing the board plus this std"}
dock_goal_range_m: {type: float, min: 0.2, max: 3.0, config: control_sim.dock.DockConfig.goal_range_m, doc: "docking pose: this far in front of the board, centred, facing it"}
k_rho: {type: float, gt: 0, config: control_sim.dock.DockConfig.k_rho, doc: "polar controller gain (> 0)"}
k_alpha: {type: float, gt: k_rho, config: control_sim.dock.DockConfig.k_alpha, doc: "polar controller gain (k_alpha - k_rho > 0)"}
k_beta: {type: float, lt: 0, config: control_sim.dock.DockConfig.k_beta, doc: "polar controller gain (< 0)"}
dock_v_max_m_s: {type: float, min: 0.01, max: 3.0, config: control_sim.dock.DockConfig.v_max_m_s, doc: "speed limit"}
dock_omega_max_rad_s: {type: float, min: 0.01, max: 10.0, config: control_sim.dock.DockConfig.omega_max_rad_s, doc: "turn-rate limit"}
dock_rho_align_m: {type: float, min: 0.0, max: 1.0, config: control_sim.dock.DockConfig.rho_align_m, doc: "switch to final alignment this close to the goal"}
dock_control_hz: {type: float, min: 1.0, max: 200.0, config: control_sim.dock.DockConfig.control_hz, doc: "controller rate"}
dock_vision_hz: {type: float, min: 0.1, max: 100.0, config: control_sim.dock.DockConfig.vision_hz, doc: "rendered frames per second"}
dock_horizon_s: {type: float, min: 1.0, max: 600.0, config: control_sim.dock.DockConfig.horizon_s, doc: "time limit of a docking run"}
dock_noise_px: {type: float, min: 0.0, max: 20.0, config: control_sim.dock.DockConfig.noise_px, doc: "noise added to both pipelines' image points"}
dock_max_reproj_px: {type: float, min: 0.1, max: 100.0, config: control_sim.dock.DockConfig.max_reproj_px, doc: "a pose reprojecting worse than this (RMS) is discarded"}
dock_max_lateral_sd_cm: {type: float, min: 0.01, max: 1000.0, doc: "a recommended pose whose lateral standard deviation (its covariance, first order) is larger is discarded (a gate against outliers; single frames at the docking starts have about 2 cm)"}
dock_odom_noise_rel: {type: float, min: 0.0, max: 1.0, config: control_sim.dock.DockConfig.odom_noise_rel, doc: "wheel slip (relative std) between vision frames"}
dock_success_cm: {type: float, min: 0.01, max: 100.0, config: control_sim.dock.DockConfig.success_cm, doc: "success: final position error at most this (issue: 1 cm)"}
dock_success_deg: {type: float, min: 0.01, max: 90.0, config: control_sim.dock.DockConfig.success_deg, doc: "success: final heading error at most this (issue: 1 deg)"}
c920_fx_px: {type: float, min: 1.0, doc: "docking camera (as notebook 06) focal x at 960x720"}
c920_fy_px: {type: float, min: 1.0, doc: "focal y"}
c920_cx_px: {type: float, doc: "principal point x"}
c920_cy_px: {type: float, doc: "principal point y"}
c920_k1: {type: float, min: -1.0, max: 1.0, doc: "radial distortion k1"}
c920_k2: {type: float, min: -1.0, max: 1.0, doc: "radial distortion k2"}
c920_height_m: {type: float, min: 0.05, max: 3.0, doc: "camera height on the base"}
