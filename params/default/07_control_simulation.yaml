# Notebook 07, default profile. Keys and ranges: src/kpwork/assets/params_schema.yaml
seed: 0
calibration_dir: data/calibration/default
detector_panda_path: data/models/default/detector_panda_learned.pt
detector_panda_prior_path: data/models/default/detector_panda_clean.pt  # seed 000's prior method: labels by calibration and kinematics (notebook 04's clean condition)
detector_excavator_path: data/models/default/detector_excavator_learned.pt
detector_min_score: 0.0
detector_passes: coarse_only  # notebook 04: the context passes bought little at 3x the time (passes_* metrics)
camera_noise_dn: 2.0  # a webcam-like sensor noise; repeated runs differ by it
render_frames: true
workers: 2  # moves in parallel processes; the figures do not depend on it
margin_px: 20.0
# seed 000: 20 targets of the planar Panda, adaptive (model-free) IBVS, gains tuned for the
# lowest rise time with overshoot <= 5 %
vs_targets: 20
vs_offset_rad: 0.5
vs_noise_px: 2.0
vs_rate_hz: 10.0
vs_horizon_s: 15.0
vs_dq_max_rad_s: 0.5
vs_joint_tau_s: 0.15
vs_explore_rad: 0.08
vs_update_step_rad: 0.1
vs_estimator: broyden
vs_forgetting: 0.95
vs_gain_ladder: [0.3, 0.5, 0.8, 1.2, 1.8, 2.5]
vs_max_overshoot_pct: 5.0
vs_tune_targets: 4
vs_rest_frames: 10
vs_success_px: 3.0
vs_repeats: 5
# seed 002 ch. 5: kp 180, ki 0.5 (0.8 for theta_4), kd 2, PWM +-200, deadband < 50,
# Algorithm 2, 1.33 s latency, 0.7 Hz Butterworth at 5 Hz (eq. 5.2)
pid_targets: 40  # held-out moves, drawn after the motor is frozen (issue 34: at least 40)
pid_offset_rad: 0.6
pid_noise_px: 1.0
pid_min_score: 0.3
pid_error_model_frames: 60  # the detector's errors along/across each link, on frames of their own
pid_latency_s: 1.33
pid_fs_hz: 5.0
pid_horizon_s: 30.0
pid_limit_margin_rad: 0.2  # a solve this far past the joint limits followed a misdetected keypoint
pid_stale_stop_s: 1.0  # 5 frames without a fresh solve stop the arm (notebook 07, section 2)
pid_kp: [180, 180, 180, 180]
pid_ki: [0.5, 0.5, 0.5, 0.8]
pid_kd: [2, 2, 2, 2]
pid_gain_unit: deg  # kp 180 PWM per degree of error (seed 002 Table 5.1 and Algorithm 2; notebook 07)
pid_pwm_limit: 200.0
pid_tol_rad: 0.05
filter_order: 2
filter_cutoff_hz: 0.7
motor_rate_per_pwm: 0.0019048  # 0.4 rad/s (the URDF velocity limit) at PWM 255, above the 45 deadband
motor_rate_source: urdf_velocity  # seed 002 Appendix A; not the success rate (notebook 07, section 2)
motor_deadband_pwm: 45.0
backlash_rad: 0.01
model_rate_rel_err: 0.1
la_tol_rad: 0.01
la_deadband_pwm: 45.0
la_resume_rad: 0.02  # the floor; la_resume_z gates by the estimate's own sd
la_resume_z: 2.0  # and beyond 2 sd of the estimate (notebook 07, section 2: 24-36 % of still poses err beyond 1 sd)
la_abandon_past: true  # a correction that fresh estimates say went past the reference stops
la_dead_reckon: true  # a joint left on two mirror IK branches follows the motor model
la_resume_window_s: 4.0
la_filter_cutoff_hz: 0.3
la_gain_unit: rad
pid_motor_rate_sweep: [0.0002, 0.0005, 0.001, 0.0019048, 0.0026]
pid_sweep_targets: 10
pid_success_ee_cm: 2.0
pid_stationary_deg: 0.5
pid_hold_s: 5.0
# docking on seed 004's board (as notebook 06)
dock_starts: 10
dock_range_min_m: 0.9
dock_range_max_m: 1.5
dock_lateral_frac: 0.3
dock_yaw_jitter_deg: 3.0
dock_goal_range_m: 0.5
k_rho: 0.5
k_alpha: 1.5
k_beta: -0.4
dock_v_max_m_s: 0.25
dock_omega_max_rad_s: 0.6
dock_rho_align_m: 0.03
dock_control_hz: 10.0
dock_vision_hz: 5.0
dock_horizon_s: 40.0
dock_noise_px: 0.5
dock_max_reproj_px: 3.0
dock_max_lateral_sd_cm: 5.0  # against outliers: a 1.0 cm gate (the docking tolerance) stalled docking at its starts, whose single-frame lateral sd is about 2 cm (0.1 success, 2026-12-18)
dock_odom_noise_rel: 0.05
dock_success_cm: 1.0
dock_success_deg: 1.0
c920_fx_px: 935.0
c920_fy_px: 933.0
c920_cx_px: 482.0
c920_cy_px: 357.5
c920_k1: 0.08
c920_k2: -0.2
c920_height_m: 0.45
