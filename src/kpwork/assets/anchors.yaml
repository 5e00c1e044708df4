# Paper anchors and issue targets, per stage and metric. reports/index.html shows each metric
# beside these. paper: the number the seed reports (or what it reported instead); source: where;
# target: the bar the workbook's issue sets ("<= x", ">= x").

01_camera_calibration:
  fx_rel_err: {target: "<= 0.002", paper: "not reported (K only: fx 918.6686 at 1280x720)", source: "seed 002 eq. 4.7"}
  fy_rel_err: {target: "<= 0.002", paper: "not reported (fy 918.4182)", source: "seed 002 eq. 4.7"}
  cx_rel_err: {target: "<= 0.002", paper: "not reported (cx 639.3897)", source: "seed 002 eq. 4.7"}
  cy_rel_err: {target: "<= 0.002", paper: "not reported (cy 361.0150)", source: "seed 002 eq. 4.7"}
  rms_reproj_px: {target: "<= 0.3", paper: "not reported", source: "seed 001 §3.1; seed 002 §4.1.1.1"}
  lens_max_disp_px: {paper: "distortion 'auto-rectified', coefficients not reported", source: "seed 002 §4.1.1.1"}
  fx_rel_err_checkerboard: {paper: "checkerboard + findChessboardCorners", source: "seed 001 §3.1 Fig. 3"}
  rms_reproj_px_checkerboard: {paper: "not reported", source: "seed 001 §3.1"}
  stereo_baseline_err_mm: {target: "<= 1.0", paper: "not reported", source: "seed 001 §3.3"}
  stereo_rot_err_deg: {target: "<= 0.1", paper: "not reported", source: "seed 001 §3.3"}
  extrinsic_trans_err_mm: {target: "<= 2.0", paper: "g_cw by checkerboard + Vicon, error not reported", source: "seed 002 §4.1.2 eq. 4.11"}
  extrinsic_rot_err_deg: {target: "<= 0.1", paper: "not reported", source: "seed 002 §4.1.2"}
  elapsed_s: {target: "<= 180", paper: "", source: "issue: default profile on a 2-core CPU"}

06_solvepnp_failure:
  repro_lateral_err_cm_paper_setup_dock: {paper: "10-50 cm lateral error (all locations)", source: "seed 004 §4 Fig. 2, abstract"}
  repro_lateral_err_cm_paper_setup_amcl: {paper: "10-50 cm", source: "seed 004 §4 Fig. 2"}
  repro_lateral_err_cm_paper_setup_left_close: {paper: "10-50 cm", source: "seed 004 §4 Fig. 2"}
  repro_lateral_err_cm_paper_setup_left_far: {paper: "10-50 cm; estimates close to those at amcl", source: "seed 004 §4 Fig. 2"}
  repro_lateral_err_cm_paper_setup_right_close: {paper: "10-50 cm", source: "seed 004 §4 Fig. 2"}
  repro_lateral_err_cm_paper_setup_right_far: {paper: "10-50 cm", source: "seed 004 §4 Fig. 2"}
  repro_lateral_err_cm_paper_setup_mean: {paper: "10-50 cm, systematic", source: "seed 004 abstract, §5"}
  repro_flip_rate_iterative: {paper: "'almost all' ITERATIVE estimates point-reflected", source: "seed 004 §4 Fig. 2"}
  recommended_flip_rate: {target: "<= 0", paper: "not reported (no working estimator)", source: "issue 7: >= 1000 trials at 1-4 px"}
  recommended_lateral_rmse_over_crlb: {target: "<= 1.2", paper: "not reported", source: "issue 7: 1 px noise at the six locations"}
  recommended_lateral_rmse_cm_1px_0p5m: {paper: "not reported (robot never docked)", source: "issue 7"}
  recommended_lateral_rmse_cm_1px_1p5m: {paper: "not reported", source: "issue 7"}
  recommended_mc_trials: {target: ">= 1000", paper: "", source: "issue 7"}
  elapsed_s: {paper: "", source: "issue 7: default profile, a few minutes on a 2-core CPU"}
05_pose_recovery:
  fk_max_err_m: {target: "<= 1e-6", paper: "POE from the URDF, not checked", source: "seed 002 eqs. 4.12-4.23"}
  jacobian_max_rel_err: {target: "<= 1e-5", paper: "Eigen NumericalDiff (finite differences)", source: "seed 002 §4.4"}
  excavator_mae_deg_noise1px: {paper: "3.28 deg (detected keypoints, real excavator)", source: "seed 002 Table 4.6"}
  excavator_mae_over_crlb_noise1px: {target: "<= 1.2", paper: "not reported", source: "issue 6"}
  panda_mae_over_crlb_noise1px: {target: "<= 1.2", paper: "not reported", source: "issue 6 (same bar, planar Panda)"}
  panda_mae_deg_noise1px: {paper: "Baxter 3.23-6.52 deg per joint (DREAM keypoints)", source: "seed 002 Table 4.1"}
  excavator_mae_deg_detector: {target: "<= 2.0", paper: "VECTOR 3.28; CRAVES 4.18; RoboPose 5.4 deg", source: "seed 002 Table 4.6"}
  excavator_mae_deg_dist3d: {paper: "3D distance method: 'inconsistent results with low accuracy'", source: "seed 002 §4.3.2"}
  excavator_mae_deg_oks: {paper: "OKS: dropped, k_i too sensitive", source: "seed 002 §4.3.3.2, §4.4"}
  excavator_traj1_mae_deg_unfiltered: {paper: "2.270 / 0.836 / 2.405 / 5.192 deg per joint", source: "seed 002 Table 4.2"}
  excavator_traj1_mae_deg_filtered: {paper: "2.410 / 0.974 / 2.719 / 5.347 deg", source: "seed 002 Table 4.2"}
  excavator_traj2_mae_deg_unfiltered: {paper: "3.020 / 1.437 / 2.411 / 4.316 deg", source: "seed 002 Table 4.3"}
  excavator_traj2_mae_deg_filtered: {paper: "3.126 / 1.843 / 2.880 / 4.887 deg", source: "seed 002 Table 4.3"}
  excavator_traj3_mae_deg_unfiltered: {paper: "4.832 / 1.072 / 3.276 / 5.188 deg", source: "seed 002 Table 4.4"}
  excavator_traj3_mae_deg_filtered: {paper: "5.051 / 1.235 / 3.823 / 5.896 deg", source: "seed 002 Table 4.4"}
  excavator_traj4_mae_deg_unfiltered: {paper: "4.552 / 1.346 / 2.353 / 4.899 deg", source: "seed 002 Table 4.5"}
  excavator_traj4_mae_deg_filtered: {paper: "4.861 / 1.656 / 2.897 / 5.724 deg", source: "seed 002 Table 4.5"}
  filter_delay_s: {paper: "a 'slight time shift' (not measured)", source: "seed 002 §5.2 Fig. 5.5"}
  butterworth_coeff_max_abs_err: {target: "<= 5e-5", paper: "b 0.1174 0.2347 0.1174; a 1 -0.8252 0.2946", source: "seed 002 eq. 5.2"}
  solve_ms_median: {target: "<= 1.0", paper: "about 1330 ms per frame (detection and solve)", source: "seed 002 §5.4"}
  solve_ms_p99: {paper: "not reported", source: "issue 6"}
  solve_ms_median_scipy: {paper: "Eigen LM (maxfev 350, xtol 1e-10)", source: "seed 002 §4.4"}

02_synthetic_pairs:
  label_err_mean_px: {target: "<= 0.15", paper: "not measurable (no ground truth for real markers)", source: "seed 000 §III-A.2; issue 3"}
  label_err_p99_px: {target: "<= 0.5", paper: "not reported", source: "issue 3"}
  label_err_mean_px_1x: {paper: "", source: "the same markers re-detected on the 1x image only"}
  corner_mean_offset_mean_px: {paper: "centre = ArUco centre (method not stated)", source: "seed 000 §III-A.3"}
  marker_detect_rate: {target: ">= 0.99", paper: "not reported", source: "issue 3: side >= 15 px, normal within 60 deg"}
  marker_detect_rate_all: {paper: "not reported", source: "issue 3"}
  pairs_per_s: {target: ">= 10", paper: "not reported (real photographs)", source: "issue 3: 2-core CPU"}
  render_only_per_s: {paper: "", source: "issue 3: pybullet alone, same run"}
  n_pairs_panda_train: {target: ">= 2000", paper: "several thousand (image 004136.jpg)", source: "seed 000 §III-A.3"}
  n_pairs_excavator_train: {target: ">= 1000", paper: "small hand-labelled set", source: "seed 002 §3.4"}

03_inpainting:
  psnr_mask_db_learned: {paper: "judged by eye (LaMa big-lama fine-tuned, 80 epochs, batch 30)", source: "seed 000 §III-A.1, Fig. 3"}
  psnr_mask_db_telea: {paper: "not used", source: "seed 000 §III-A.1"}
  psnr_gain_learned_over_telea_db: {target: ">= 3.0", paper: "", source: "issue 4"}
  ssim_mask_learned: {paper: "not reported", source: "seed 000"}
  train_s: {target: "<= 600", paper: "80 epochs on a GPU", source: "issue 4: default profile, 2-core CPU"}
  inpaint_images_per_s_learned: {target: ">= 10", paper: "not reported", source: "issue 4: 640x480"}

04_train_keypoints:
  err_mean_px_learned: {target: "<= 1.5", paper: "2.19 px (Keypoint R-CNN, 20 configurations)", source: "seed 000 §IV-A"}
  within5_learned: {target: ">= 0.99", paper: "0.9875", source: "seed 000 §IV-A"}
  within10_learned: {target: ">= 1.0", paper: "1.0", source: "seed 000 §IV-A"}
  oks_ap_learned: {target: ">= 0.95", paper: "0.987 keypoint AP (excavator)", source: "seed 002 Table 3.1"}
  err_mean_px_learned_excavator: {paper: "not reported (AP 0.987)", source: "seed 002 §3.4"}
  err_mean_px_markers: {paper: "not tested", source: "issue 5: trained on marker images"}
  err_mean_px_clean: {paper: "not possible on real data", source: "issue 5: oracle"}
  learned_over_clean_err_ratio: {target: "<= 1.2", paper: "", source: "issue 5"}
  infer_ms_per_frame: {target: "<= 25", paper: "real time (GPU)", source: "issue 5: batch 1, 2-core CPU"}
  train_s_per_condition: {target: "<= 900", paper: "30 epochs, batch 4, GPU", source: "issue 5: default profile"}
  eval20_err_mean_px: {paper: "2.19 px", source: "seed 000 §IV-A (20 configurations)"}

07_control_simulation:
  vs_success_rate: {target: ">= 1.0", paper: "20 of 20 targets reached", source: "seed 000 §IV-B; issue 8"}
  vs_overshoot_pct_mean: {target: "<= 5", paper: "3.43 ± 3.28 % (prior method 2.9 ± 2.73)", source: "seed 000 Table I"}
  vs_rise_s_mean: {paper: "system 5.85 ± 2.9 s (prior 6.16 ± 2.10)", source: "seed 000 Table I"}
  vs_settling_s_mean: {paper: "system 8.31 ± 2.9 s (prior 11.29 ± 2.42)", source: "seed 000 Table I"}
  vs_ee_rise_s_mean: {paper: "end effector 5.435 ± 2.65 s", source: "seed 000 Table I"}
  vs_ee_settling_s_mean: {paper: "end effector 7.72 ± 3.1 s", source: "seed 000 Table I"}
  vs_settling_s_std: {paper: "system settling 9.12 ± 0.23 s over 5 runs", source: "seed 000 Table II"}
  vs_rise_s_std: {paper: "system rise 6.82 ± 0.11 s over 5 runs", source: "seed 000 Table II"}
  vs_overshoot_pct_std: {paper: "overshoot 1.096 ± 0.27 %", source: "seed 000 Table II"}
  vs_success_rate_gt: {paper: "", source: "issue 8: true keypoints, so perception's cost is visible"}
  pid_success_rate: {target: ">= 0.95", paper: "88.6 % (CRAVES 59.3 %)", source: "seed 002 Table 5.2, Table 5.3; issue 8"}
  pid_success_rate_latency_aware: {target: ">= 0.95", paper: "not reported", source: "issue 8"}
  pid_ee_err_cm_mean: {target: "<= 1.78", paper: "1.78 cm (CRAVES 2.66 cm)", source: "seed 002 Table 5.2, Table 5.3"}
  pid_ee_err_cm_mean_latency_aware: {target: "<= 1.78", paper: "not reported", source: "issue 8"}
  pid_joint_err_deg_mean: {paper: "3.696 deg (|theta_gt - theta_r|, mean of 4 joints)", source: "seed 002 Table 5.1"}
  pid_tail_swing_deg_mean: {paper: "steady oscillation of about ±4-5 deg in some runs", source: "seed 002 §5.5.1 Fig. 5.9"}
  pid_time_s_mean: {paper: "6.5 s (CRAVES 21.2 s)", source: "seed 002 Table 5.2"}
  dock_success_rate_recommended: {target: ">= 1.0", paper: "never docked", source: "seed 004 §5; issue 8"}
  dock_pos_err_cm_mean: {target: "<= 1.0", paper: "not reported", source: "issue 8"}
  dock_yaw_err_deg_mean: {target: "<= 1.0", paper: "not reported", source: "issue 8"}
  dock_success_rate_paper_pipeline: {paper: "0 (never docked)", source: "seed 004 abstract, §5"}
  loop_hz: {paper: "about 0.75 Hz (1.33 s per frame)", source: "seed 002 §5.5.1"}
