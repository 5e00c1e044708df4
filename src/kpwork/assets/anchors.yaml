# Paper anchors and issue targets, per stage (notebook stem) and metric. reports/index.html and
# each notebook's last cell (kpwork.report.comparison_table) show every metric beside its entry.
#
# Schema (checked when kpwork.report loads this file; a bad entry is an error naming its stage
# and metric):
#   seed:   "000".."004", the study (shared/seeds/) the entry refers to; "none" for a quantity
#           of the workbook's own that no seed addresses (run time, trial counts).
#   source: where in that seed: section, table, equation, figure ("Table 4.1", "§5.5.1");
#           for seed "none", the issue that defines the metric.
#   kind:   comparable  the seed reports this quantity under the same conditions as our figure;
#                       its target is judged (pass/fail).
#           context     the seed reports a figure for this or a related quantity, but not under
#                       our conditions (real robot against synthetic images, moving against
#                       static, another robot) or not defined as ours; shown beside our figure,
#                       never judged, even where a target is given.
#           workbook    the seed reports no figure for this quantity; `paper` says "not
#                       reported" (and what the seed says instead); the target, if any, is the
#                       workbook's own bar and is judged.
#   reason: why that kind, in a few words.
#   paper:  the seed's figure, quoted exactly, or "not reported ..." (required for comparable
#           and context).
#   target: optional, the workbook issue's bar: "<= x", ">= x", "< x", "> x" or "== x".
#   target_from: optional, the issue that set the target and under what conditions.

01_camera_calibration:
  fx_rel_err:
    seed: "002"
    source: "eq. 4.7"
    kind: workbook
    reason: "the thesis gives its calibrated K, no calibration error; ours is the error against a known synthetic camera"
    paper: "not reported (K only: fx 918.6686; RGB frames 1280 X 720, §2.1.2.1)"
    target: "<= 0.002"
  fy_rel_err:
    seed: "002"
    source: "eq. 4.7"
    kind: workbook
    reason: "K without an error"
    paper: "not reported (fy 918.4182)"
    target: "<= 0.002"
  cx_rel_err:
    seed: "002"
    source: "eq. 4.7"
    kind: workbook
    reason: "K without an error"
    paper: "not reported (cx 639.3897)"
    target: "<= 0.002"
  cy_rel_err:
    seed: "002"
    source: "eq. 4.7"
    kind: workbook
    reason: "K without an error"
    paper: "not reported (cy 361.0150)"
    target: "<= 0.002"
  rms_reproj_px:
    seed: "002"
    source: "§4.1.1.1"
    kind: workbook
    reason: "checkerboard calibration described, no reprojection error (seed 001 §3.1 gives none either)"
    paper: "not reported"
    target: "<= 0.3"
  photo_fx_rel_err:
    seed: "001"
    source: "§3.1"
    kind: workbook
    reason: "seed 001 calibrates real cameras from chessboard photos and reports no calibration error; ours: photo-like renders of a known camera, the default detector"
    paper: "not reported"
    target: "<= 0.001"
    target_from: "issue 36 (default profile, notebook 01)"
  photo_detect_rate:
    seed: "001"
    source: "§3.1"
    kind: workbook
    reason: "no detection rate reported for its chessboard photos"
    paper: "not reported"
    target: ">= 0.95"
    target_from: "issue 36 (default profile, notebook 01)"
  fx_rel_diff_vs_opencv:
    seed: "none"
    source: "issue 36"
    kind: workbook
    reason: "kpwork's calibration against plain cv2.calibrateCamera on the same corners"
    paper: "not reported"
    target: "<= 0.001"
  lens_max_disp_px:
    seed: "002"
    source: "§4.1.1.1"
    kind: workbook
    reason: "distortion coefficients withheld"
    paper: "not reported (distortion 'auto-rectified', coefficients 'not reported here')"
  fx_rel_err_checkerboard:
    seed: "001"
    source: "§3.1, Figure 3"
    kind: workbook
    reason: "chessboard calibration described, no intrinsics or errors given"
    paper: "not reported (checkerboard, OpenCV findChessboardCorners)"
  rms_reproj_px_checkerboard:
    seed: "001"
    source: "§3.1"
    kind: workbook
    reason: "no reprojection error given"
    paper: "not reported"
  stereo_baseline_err_mm:
    seed: "001"
    source: "§3.3"
    kind: workbook
    reason: "stereo geometry described, no baseline or its error given"
    paper: "not reported"
    target: "<= 1.0"
  stereo_rot_err_deg:
    seed: "001"
    source: "§3.3"
    kind: workbook
    reason: "no relative rotation or its error given"
    paper: "not reported"
    target: "<= 0.1"
  extrinsic_trans_err_mm:
    seed: "002"
    source: "§4.1.2, eq. 4.11"
    kind: workbook
    reason: "g_cw given without an error"
    paper: "not reported (g_cw by checkerboard and Vicon, eq. 4.11)"
    target: "<= 2.0"
  extrinsic_rot_err_deg:
    seed: "002"
    source: "§4.1.2, eq. 4.11"
    kind: workbook
    reason: "g_cw given without an error"
    paper: "not reported"
    target: "<= 0.1"
  elapsed_s:
    seed: "none"
    source: "issue: default profile on a 2-core CPU"
    kind: workbook
    reason: "run time of this notebook"
    paper: "not reported"
    target: "<= 180"

06_solvepnp_failure:
  repro_lateral_err_cm_paper_setup_dock:
    seed: "004"
    source: "abstract; §4, Figure 2 (plotted, no per-location value)"
    kind: context
    reason: "real robot and camera; ours simulated at location coordinates we chose; the range covers all estimates, not this location"
    paper: "'off by ten to fifty centimeters' (all estimates)"
  repro_lateral_err_cm_paper_setup_amcl:
    seed: "004"
    source: "abstract; §4, Figure 2"
    kind: context
    reason: "real robot against simulated locations of our choosing; no per-location value"
    paper: "'off by ten to fifty centimeters' (all estimates)"
  repro_lateral_err_cm_paper_setup_left_close:
    seed: "004"
    source: "abstract; §4, Figure 2"
    kind: context
    reason: "real robot against simulated locations of our choosing; no per-location value"
    paper: "'off by ten to fifty centimeters' (all estimates)"
  repro_lateral_err_cm_paper_setup_left_far:
    seed: "004"
    source: "abstract; §4, Figure 2"
    kind: context
    reason: "real robot against simulated locations of our choosing; no per-location value"
    paper: "'off by ten to fifty centimeters' (all estimates); left_far estimates 'very close to the estimates for K_{amcl}'"
  repro_lateral_err_cm_paper_setup_right_close:
    seed: "004"
    source: "abstract; §4, Figure 2"
    kind: context
    reason: "real robot against simulated locations of our choosing; no per-location value"
    paper: "'off by ten to fifty centimeters' (all estimates)"
  repro_lateral_err_cm_paper_setup_right_far:
    seed: "004"
    source: "abstract; §4, Figure 2"
    kind: context
    reason: "real robot against simulated locations of our choosing; no per-location value"
    paper: "'off by ten to fifty centimeters' (all estimates)"
  repro_lateral_err_cm_paper_setup_mean:
    seed: "004"
    source: "abstract; §5"
    kind: context
    reason: "real robot, cause unknown; ours a simulated reproduction whose size follows our location coordinates"
    paper: "'off by ten to fifty centimeters', 'systematically inaccurate' in x"
  repro_flip_rate_iterative:
    seed: "004"
    source: "§4, Figure 2"
    kind: context
    reason: "real images; ours simulated boxes and noise"
    paper: "ITERATIVE 'flipped the signs for all three axis in almost all estimates'"
  recommended_flip_rate:
    seed: "004"
    source: "§4"
    kind: workbook
    reason: "the seed found no estimator that worked; the recommended solver is ours"
    paper: "not reported"
    target: "<= 0"
    target_from: "issue 7: >= 1000 trials at 1-4 px"
  recommended_lateral_rmse_over_crlb:
    seed: "004"
    source: "§4"
    kind: workbook
    reason: "no CRLB or working estimator in the seed"
    paper: "not reported"
    target: "<= 1.2"
    target_from: "issue 7: 1 px noise at the six locations"
  recommended_lateral_rmse_cm_1px_0p5m:
    seed: "004"
    source: "§5"
    kind: workbook
    reason: "the seed's estimates were never good enough to dock"
    paper: "not reported"
    target_from: "issue 7"
  recommended_lateral_rmse_cm_1px_1p5m:
    seed: "004"
    source: "§5"
    kind: workbook
    reason: "as above"
    paper: "not reported"
    target_from: "issue 7"
  recommended_mc_trials:
    seed: "none"
    source: "issue 7"
    kind: workbook
    reason: "size of our own Monte Carlo study"
    paper: "not reported"
    target: ">= 1000"
  elapsed_s:
    seed: "none"
    source: "issue 7: default profile, a few minutes on a 2-core CPU"
    kind: workbook
    reason: "run time of this notebook"
    paper: "not reported"

05_pose_recovery:
  fk_max_err_m:
    seed: "002"
    source: "eqs. 4.12-4.23"
    kind: workbook
    reason: "POE forward kinematics from the URDF, never checked against another model"
    paper: "not reported (POE from the URDF)"
    target: "<= 1e-6"
  jacobian_max_rel_err:
    seed: "002"
    source: "§4.4"
    kind: workbook
    reason: "the thesis differentiates numerically and reports no Jacobian error"
    paper: "not reported (Eigen NumericalDiff)"
    target: "<= 1e-5"
  excavator_mae_deg_noise1px:
    seed: "002"
    source: "Table 4.6"
    kind: context
    reason: "real excavator, detected keypoints, real-time; ours static synthetic poses with 1 px keypoint noise"
    paper: "Joint angle error: 3.28° (real-time processing)"
  excavator_mae_over_crlb_noise1px:
    seed: "002"
    source: "§4.4"
    kind: workbook
    reason: "no CRLB in the thesis"
    paper: "not reported"
    target: "<= 1.2"
    target_from: "issue 6"
  panda_mae_over_crlb_noise1px:
    seed: "002"
    source: "§4.4"
    kind: workbook
    reason: "no CRLB; the thesis solves Baxter and the excavator, not a Panda"
    paper: "not reported"
    target: "<= 1.2"
    target_from: "issue 6 (same bar, planar Panda)"
  panda_mae_deg_noise1px:
    seed: "002"
    source: "Table 4.1"
    kind: context
    reason: "real Baxter over 185 s of detected keypoints; ours a planar Panda at static poses with 1 px noise"
    paper: "Baxter θ1-θ4, VECTOR 3.997 / 5.758 / 6.515 / 3.233 deg; DREAM 4.548 / 3.328 / 6.251 / 4.491 deg"
  excavator_mae_deg_detector:
    seed: "002"
    source: "Table 4.6"
    kind: context
    reason: "real excavator in real time; ours our detector on synthetic renders; CRAVES and RoboPose are other systems"
    paper: "VECTOR 3.28° (real-time processing); CRAVES 7.13° (synthetic) and 4.18° (refined); RoboPose 5.4°"
    target: "<= 2.0"
  excavator_mae_deg_dist3d:
    seed: "002"
    source: "§4.3.2"
    kind: workbook
    reason: "method dropped without a figure"
    paper: "not reported ('inconsistent results with low accuracy')"
  excavator_mae_deg_oks:
    seed: "002"
    source: "§4.3.3.2, §4.4"
    kind: workbook
    reason: "method dropped without a figure"
    paper: "not reported (dropped: free parameters such as k_i too sensitive)"
  excavator_traj1_mae_deg_unfiltered:
    seed: "002"
    source: "Table 4.2 (successive motor actuation)"
    kind: context
    reason: "real excavator with latency, per joint; ours synthetic keypoints without latency, mean of the four joints"
    paper: "θ1-θ4 2.270 / 0.836 / 2.405 / 5.192 deg"
  excavator_traj1_mae_deg_filtered:
    seed: "002"
    source: "Table 4.2 (successive motor actuation)"
    kind: context
    reason: "as traj1 unfiltered"
    paper: "θ1-θ4 2.410 / 0.974 / 2.719 / 5.347 deg"
  excavator_traj2_mae_deg_unfiltered:
    seed: "002"
    source: "Table 4.3 (2 motors simultaneously)"
    kind: context
    reason: "real excavator with latency, per joint; ours synthetic keypoints without latency, mean of the four joints"
    paper: "θ1-θ4 3.020 / 1.437 / 2.411 / 4.316 deg"
  excavator_traj2_mae_deg_filtered:
    seed: "002"
    source: "Table 4.3 (2 motors simultaneously)"
    kind: context
    reason: "as traj2 unfiltered"
    paper: "θ1-θ4 3.126 / 1.843 / 2.880 / 4.887 deg"
  excavator_traj3_mae_deg_unfiltered:
    seed: "002"
    source: "Table 4.4 (3 motors simultaneously)"
    kind: context
    reason: "real excavator with latency, per joint; ours synthetic keypoints without latency, mean of the four joints"
    paper: "θ1-θ4 4.832 / 1.072 / 3.276 / 5.188 deg"
  excavator_traj3_mae_deg_filtered:
    seed: "002"
    source: "Table 4.4 (3 motors simultaneously)"
    kind: context
    reason: "as traj3 unfiltered"
    paper: "θ1-θ4 5.051 / 1.235 / 3.823 / 5.896 deg"
  excavator_traj4_mae_deg_unfiltered:
    seed: "002"
    source: "Table 4.5 (all motors simultaneously)"
    kind: context
    reason: "real excavator with latency, per joint; ours synthetic keypoints without latency, mean of the four joints"
    paper: "θ1-θ4 4.552 / 1.346 / 2.353 / 4.899 deg"
  excavator_traj4_mae_deg_filtered:
    seed: "002"
    source: "Table 4.5 (all motors simultaneously)"
    kind: context
    reason: "as traj4 unfiltered"
    paper: "θ1-θ4 4.861 / 1.656 / 2.897 / 5.724 deg"
  traj_mae_deg_latency_1joints:
    seed: "002"
    source: "Table 4.2 (successive motor actuation), §5.5.1"
    kind: context
    reason: "estimates 1.33 s late at 5 Hz as the thesis has them, but on our simulated trajectories, whose joint speeds the thesis does not give"
    paper: "θ1-θ4 2.270 / 0.836 / 2.405 / 5.192 deg"
  traj_mae_deg_latency_2joints:
    seed: "002"
    source: "Table 4.3 (2 motors simultaneously), §5.5.1"
    kind: context
    reason: "estimates 1.33 s late at 5 Hz as the thesis has them, but on our simulated trajectories, whose joint speeds the thesis does not give"
    paper: "θ1-θ4 3.020 / 1.437 / 2.411 / 4.316 deg"
  traj_mae_deg_latency_3joints:
    seed: "002"
    source: "Table 4.4 (3 motors simultaneously), §5.5.1"
    kind: context
    reason: "estimates 1.33 s late at 5 Hz as the thesis has them, but on our simulated trajectories, whose joint speeds the thesis does not give"
    paper: "θ1-θ4 4.832 / 1.072 / 3.276 / 5.188 deg"
  traj_mae_deg_latency_4joints:
    seed: "002"
    source: "Table 4.5 (all motors simultaneously), §5.5.1"
    kind: context
    reason: "estimates 1.33 s late at 5 Hz as the thesis has them, but on our simulated trajectories, whose joint speeds the thesis does not give"
    paper: "θ1-θ4 4.552 / 1.346 / 2.353 / 4.899 deg"
  filter_delay_s:
    seed: "002"
    source: "§5.2, Figure 5.5"
    kind: workbook
    reason: "the shift is shown, not measured"
    paper: "not reported (a 'slight time shift')"
  butterworth_coeff_max_abs_err:
    seed: "002"
    source: "eq. 5.2"
    kind: comparable
    reason: "the same second-order 0.7 Hz low-pass design; the sampling rate (5 Hz) is our reading, the thesis does not state it"
    paper: "b 0.1174 0.2347 0.1174; a 1 -0.8252 0.2946"
    target: "<= 5e-5"
  solve_ms_median:
    seed: "002"
    source: "§5.5.1"
    kind: context
    reason: "a different quantity: their latency of the whole joint computation; ours the LM solve alone on a 2-core CPU"
    paper: "latency '≈ 1.33 sec' in the joint computation"
    target: "<= 1.0"
    target_from: "issue 6"
  solve_ms_p99:
    seed: "002"
    source: "§4.4"
    kind: workbook
    reason: "no solve time given"
    paper: "not reported"
    target_from: "issue 6"
  solve_ms_median_scipy:
    seed: "002"
    source: "§4.4"
    kind: workbook
    reason: "no solve time given"
    paper: "not reported (Eigen LM, maxfev = 350, xtol = 1.0e-10, factor = 0.1)"

02_synthetic_pairs:
  label_err_mean_px:
    seed: "000"
    source: "§III-A.2"
    kind: workbook
    reason: "labels are the detected marker centres; no ground truth to measure them against"
    paper: "not reported"
    target: "<= 0.15"
    target_from: "issue 3"
  label_err_p99_px:
    seed: "000"
    source: "§III-A.2"
    kind: workbook
    reason: "as label_err_mean_px"
    paper: "not reported"
    target: "<= 0.5"
    target_from: "issue 3"
  label_err_mean_px_1x:
    seed: "000"
    source: "§III-A.2"
    kind: workbook
    reason: "the same markers re-detected on the 1x image only"
    paper: "not reported"
  corner_mean_offset_mean_px:
    seed: "000"
    source: "§III-A.2, §III-A.3"
    kind: workbook
    reason: "how the centre is computed is not stated"
    paper: "not reported (labels: the 'center coordinates of the ArUco markers')"
  marker_detect_rate:
    seed: "000"
    source: "§III-A.2"
    kind: workbook
    reason: "markers are detected automatically, no rate given"
    paper: "not reported"
    target: ">= 0.99"
    target_from: "issue 3: side >= 15 px, normal within 60 deg"
  marker_detect_rate_all:
    seed: "000"
    source: "§III-A.2"
    kind: workbook
    reason: "no rate given"
    paper: "not reported"
    target_from: "issue 3"
  pairs_per_s:
    seed: "000"
    source: "§III-A"
    kind: workbook
    reason: "the seed photographs real pairs"
    paper: "not reported"
    target: ">= 10"
    target_from: "issue 3: 2-core CPU"
  render_only_per_s:
    seed: "none"
    source: "issue 3: pybullet alone, same run"
    kind: workbook
    reason: "speed of our renderer"
    paper: "not reported"
  n_pairs_panda_train:
    seed: "000"
    source: "§III-A.3"
    kind: workbook
    reason: "no image count given; the sample label's id is 4136"
    paper: "not reported (sample image '004136.jpg')"
    target: ">= 2000"
  n_pairs_excavator_train:
    seed: "002"
    source: "§3.5.1"
    kind: context
    reason: "hand-labelled photographs, split 9:1 train/test; ours rendered pairs"
    paper: "350 images of the excavator"
    target: ">= 1000"

03_inpainting:
  psnr_mask_db_learned:
    seed: "000"
    source: "§III-A.1, Figure 3"
    kind: workbook
    reason: "the fill is shown, not scored"
    paper: "not reported (LaMa big-lama fine-tuned, 80 epochs of batch size 30)"
  psnr_mask_db_telea:
    seed: "000"
    source: "§III-A.1"
    kind: workbook
    reason: "Telea is our baseline; the seed considered CoModGAN and LaMa"
    paper: "not reported"
  psnr_gain_learned_over_telea_db:
    seed: "000"
    source: "§III-A.1"
    kind: workbook
    reason: "no score of the fill"
    paper: "not reported"
    target: ">= 3.0"
    target_from: "issue 4"
  psnr_gain_paired_exemplar_over_telea_db:
    seed: "000"
    source: "§III-A.1"
    kind: workbook
    reason: "an upper bound no real rig has: the inpainter learns from clean renders of the labelled configurations"
    paper: "not reported"
  learned_protocol:
    seed: "000"
    source: "§III-A"
    kind: workbook
    reason: "what the learned inpainter may read: marker-free images at other configurations, and the labelled marker images' masks and marker centres"
    paper: "not reported (LaMa fine-tuned on a separate set of marker-free photos)"
  ssim_mask_learned:
    seed: "000"
    source: "§III-A.1"
    kind: workbook
    reason: "no score of the fill"
    paper: "not reported"
  train_s:
    seed: "000"
    source: "§III-A.1"
    kind: workbook
    reason: "no training time given"
    paper: "not reported (80 epochs of batch size 30)"
    target: "<= 600"
    target_from: "issue 4: default profile, 2-core CPU"
  inpaint_images_per_s_learned:
    seed: "000"
    source: "§III-A.2"
    kind: workbook
    reason: "no speed given"
    paper: "not reported"
    target: ">= 10"
    target_from: "issue 4: 640x480"

04_train_keypoints:
  err_mean_px_learned:
    seed: "000"
    source: "§IV-A"
    kind: context
    reason: "real photographs of 20 configurations; ours synthetic renders on the cluttered test split. Our `learned` inpainter, like seed 000's LaMa fine-tuned on separate marker-free photos, trains on marker-free renders at other configurations (the unpaired split) and never sees a clean render of a labelled one"
    paper: "2.19 pixels"
    target: "<= 1.5"
  within5_learned:
    seed: "000"
    source: "§IV-A"
    kind: context
    reason: "real photographs; ours synthetic renders"
    paper: "98.75 % below 5 px"
    target: ">= 0.99"
  within10_learned:
    seed: "000"
    source: "§IV-A"
    kind: context
    reason: "real photographs; ours synthetic renders"
    paper: "100 % below 10 px"
    target: ">= 1.0"
  oks_ap_learned:
    seed: "002"
    source: "Table 3.1"
    kind: context
    reason: "another robot (the real excavator) and its hand-labelled test images"
    paper: "AP^kp 0.987 (excavator; Baxter 0.948)"
    target: ">= 0.95"
  err_mean_px_learned_plain:
    seed: "000"
    source: "§IV-A"
    kind: context
    reason: "the closest setting to seed 000's (a uniform background, as its lab's); still renders, not photographs"
    paper: "2.19 pixels"
    target: "<= 1.5"
  err_mean_px_paired_exemplar:
    seed: "000"
    source: "§III-A"
    kind: workbook
    reason: "an upper bound no real rig has: the inpainter learns from clean renders of the labelled configurations; seed 000 has no such condition"
    paper: "not reported"
  err_mean_px_learned_std:
    seed: "000"
    source: "§IV-A"
    kind: workbook
    reason: "seed 000 reports a single training"
    paper: "not reported"
  learned_protocol:
    seed: "000"
    source: "§III-A"
    kind: workbook
    reason: "what the learned condition may read: marker images with their labels and masks, and marker-free images at other configurations"
    paper: "not reported (LaMa fine-tuned on a separate set of marker-free photos)"
  err_mean_px_learned_excavator:
    seed: "002"
    source: "§3.4.3"
    kind: workbook
    reason: "no ground-truth keypoints for the excavator"
    paper: "not reported"
  err_mean_px_markers:
    seed: "000"
    source: "§III-B"
    kind: workbook
    reason: "the seed trained no detector on images with markers"
    paper: "not reported"
    target_from: "issue 5: trained on marker images"
  err_mean_px_clean:
    seed: "000"
    source: "§III-B"
    kind: workbook
    reason: "oracle training on marker-free renders, possible only with synthetic data"
    paper: "not reported"
    target_from: "issue 5: oracle"
  learned_over_clean_err_ratio:
    seed: "000"
    source: "§IV-A"
    kind: workbook
    reason: "no oracle in the seed"
    paper: "not reported"
    target: "<= 1.2"
    target_from: "issue 5"
  infer_ms_per_frame:
    seed: "000"
    source: "abstract, §IV-B"
    kind: workbook
    reason: "no time per frame given"
    paper: "not reported ('realtime')"
    target: "<= 25"
    target_from: "issue 5: batch 1, 2-core CPU"
  train_s_per_condition:
    seed: "000"
    source: "§III-B"
    kind: workbook
    reason: "no training time given"
    paper: "not reported (30 epochs, batch size 4)"
    target: "<= 900"
    target_from: "issue 5: default profile"
  eval20_err_mean_px:
    seed: "000"
    source: "§IV-A"
    kind: context
    reason: "their 20 photographed configurations; ours 20 rendered ones"
    paper: "2.19 pixels"

07_control_simulation:
  vs_success_rate_prior:
    seed: "000"
    source: "§IV-B"
    kind: workbook
    reason: "20 experiments run, no count of targets reached"
    paper: "not reported (20 vision-based control experiments)"
    target: ">= 1.0"
    target_from: "issue 33"
  vs_success_rate_proposed:
    seed: "000"
    source: "§IV-B"
    kind: workbook
    reason: "20 experiments run, no count of targets reached"
    paper: "not reported (20 vision-based control experiments)"
    target: ">= 1.0"
    target_from: "issue 33"
  vs_rise_s_mean_prior:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "6.16 ± 2.10 s (system, prior method)"
  vs_rise_s_mean_proposed:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "5.85 ± 2.9 s (system, proposed method)"
  vs_settling_s_mean_prior:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "11.29 ± 2.42 s (system, prior method)"
  vs_settling_s_mean_proposed:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "8.31 ± 2.9 s (system, proposed method)"
  vs_overshoot_pct_mean_prior:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "2.9 ± 2.73 % (prior method)"
  vs_overshoot_pct_mean_proposed:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "3.43 ± 3.28 % (proposed method)"
    target: "<= 5"
    target_from: "issue 33"
  vs_rise_s_std_proposed:
    seed: "000"
    source: "Table II"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "6.82 ± 0.11 s (system rise over the repeated runs)"
  vs_settling_s_std_proposed:
    seed: "000"
    source: "Table II"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "9.12 ± 0.23 s (system settling over the repeated runs)"
  vs_overshoot_pct_std_proposed:
    seed: "000"
    source: "Table II"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated, and our prior method's labels are marker centres without calibration error (seed 000's prior detected joint centres)"
    paper: "1.096 ± 0.27 % (overshoot over the repeated runs)"
  vs_success_rate:
    seed: "000"
    source: "§IV-B"
    kind: workbook
    reason: "20 experiments run, no count of targets reached"
    paper: "not reported (20 vision-based control experiments)"
    target: ">= 1.0"
    target_from: "issue 8"
  vs_overshoot_pct_mean:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera at their reference configurations; ours simulated"
    paper: "3.43 ± 3.28 % (prior method 2.9 ± 2.73); gains tuned so that overshoot 'remained within 5%' (§IV-B)"
    target: "<= 5"
  vs_rise_s_mean:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera; ours simulated"
    paper: "system 5.85 ± 2.9 s (prior method 6.16 ± 2.10)"
  vs_settling_s_mean:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera; ours simulated"
    paper: "system 8.31 ± 2.9 s (prior method 11.29 ± 2.42)"
  vs_ee_rise_s_mean:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera; ours simulated"
    paper: "end effector 5.435 ± 2.65 s (prior method 5.37 ± 1.66)"
  vs_ee_settling_s_mean:
    seed: "000"
    source: "Table I"
    kind: context
    reason: "real Panda and camera; ours simulated"
    paper: "end effector 7.72 ± 3.1 s (prior method 10.05 ± 3.48)"
  vs_settling_s_std:
    seed: "000"
    source: "Table II"
    kind: context
    reason: "five real runs from one start to one reference; ours simulated repeats"
    paper: "system settling 9.12 ± 0.23 s"
  vs_rise_s_std:
    seed: "000"
    source: "Table II"
    kind: context
    reason: "five real runs; ours simulated repeats"
    paper: "system rise 6.82 ± 0.11 s"
  vs_overshoot_pct_std:
    seed: "000"
    source: "Table II"
    kind: context
    reason: "five real runs; ours simulated repeats"
    paper: "overshoot 1.096 ± 0.27 %"
  vs_success_rate_gt:
    seed: "000"
    source: "§IV-B"
    kind: workbook
    reason: "true keypoints, so perception's cost is visible; no such run in the seed"
    paper: "not reported"
    target_from: "issue 8"
  pid_success_rate:
    seed: "002"
    source: "Table 5.2, Table 5.3"
    kind: context
    reason: "real excavator; ours simulated, the paper's loop with gains per degree on the held-out moves at the motor speed frozen from the URDF before any move ran; CRAVES is another arm and task"
    paper: "88.6% (CRAVES 59.3%)"
    target: ">= 0.95"
    target_from: "issue 8"
  pid_success_rate_latency_aware:
    seed: "002"
    source: "§5.5.1"
    kind: workbook
    reason: "the thesis's controller does not model its latency"
    paper: "not reported"
    target: ">= 0.95"
    target_from: "issue 8"
  pid_ee_err_cm_mean:
    seed: "002"
    source: "Table 5.2, Table 5.3"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "1.78 cm (CRAVES 2.66 cm)"
    target: "<= 1.78"
  pid_ee_err_cm_mean_latency_aware:
    seed: "002"
    source: "§5.5.1"
    kind: workbook
    reason: "no latency-aware controller in the thesis"
    paper: "not reported"
    target: "<= 1.78"
    target_from: "issue 8"
  pid_joint_err_deg_mean:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "Average 3.696 deg (|θ_gt - θ_r|)"
  pid_tail_swing_deg_mean:
    seed: "002"
    source: "§5.5.1, Figure 5.9"
    kind: context
    reason: "in some real runs only; ours the mean over simulated moves"
    paper: "fluctuation 'around ±4 - 5°'"
  pid_time_s_mean:
    seed: "002"
    source: "Table 5.2, Table 5.3"
    kind: context
    reason: "real excavator; ours simulated at the motor speed frozen from the URDF"
    paper: "6.5 s (CRAVES 21.2 s)"
  pid_success_rate_heldout_per_degree:
    seed: "002"
    source: "Table 5.2"
    kind: context
    reason: "real excavator; ours the paper's loop with its gains read per degree, 40 held-out moves at the motor speed frozen from the URDF"
    paper: "88.6%"
  pid_ee_err_cm_mean_heldout_per_degree:
    seed: "002"
    source: "Table 5.2"
    kind: context
    reason: "real excavator; ours simulated, the bucket tip"
    paper: "1.78 cm"
  pid_time_s_mean_heldout_per_degree:
    seed: "002"
    source: "Table 5.2"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "6.5 s"
  pid_ss_err_gt_deg_j1_heldout_per_degree:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "2.393 deg"
  pid_ss_err_gt_deg_j2_heldout_per_degree:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "0.716 deg"
  pid_ss_err_gt_deg_j3_heldout_per_degree:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "4.308 deg"
  pid_ss_err_gt_deg_j4_heldout_per_degree:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "7.367 deg"
  pid_success_rate_heldout_per_radian:
    seed: "002"
    source: "Table 5.2"
    kind: context
    reason: "real excavator; ours the paper's loop with its gains read per radian, 40 held-out moves at the motor speed frozen from the URDF"
    paper: "88.6%"
  pid_ee_err_cm_mean_heldout_per_radian:
    seed: "002"
    source: "Table 5.2"
    kind: context
    reason: "real excavator; ours simulated, the bucket tip"
    paper: "1.78 cm"
  pid_time_s_mean_heldout_per_radian:
    seed: "002"
    source: "Table 5.2"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "6.5 s"
  pid_ss_err_gt_deg_j1_heldout_per_radian:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "2.393 deg"
  pid_ss_err_gt_deg_j2_heldout_per_radian:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "0.716 deg"
  pid_ss_err_gt_deg_j3_heldout_per_radian:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "4.308 deg"
  pid_ss_err_gt_deg_j4_heldout_per_radian:
    seed: "002"
    source: "Table 5.1"
    kind: context
    reason: "real excavator; ours simulated"
    paper: "7.367 deg"
  pid_success_rate_latency_aware_heldout:
    seed: "002"
    source: "§5.5.1"
    kind: workbook
    reason: "the workbook's variant for the thesis's latency; the thesis has no such controller"
    paper: "not reported"
    target: ">= 0.95"
    target_from: "issue 34"
  dock_success_rate_recommended:
    seed: "004"
    source: "§5"
    kind: workbook
    reason: "the seed never attempted docking"
    paper: "not reported (docking 'could not take place')"
    target: ">= 1.0"
    target_from: "issue 8"
  dock_pos_err_cm_mean:
    seed: "004"
    source: "§5"
    kind: workbook
    reason: "no docking run"
    paper: "not reported"
    target: "<= 1.0"
    target_from: "issue 8"
  dock_yaw_err_deg_mean:
    seed: "004"
    source: "§5"
    kind: workbook
    reason: "no docking run"
    paper: "not reported"
    target: "<= 1.0"
    target_from: "issue 8"
  dock_success_rate_paper_pipeline:
    seed: "004"
    source: "abstract, §5"
    kind: workbook
    reason: "the seed never attempted docking; our figure is their pipeline driven in our simulation"
    paper: "not reported (no control commands were generated; docking 'could not take place')"
  loop_hz:
    seed: "000"
    source: "§IV-B"
    kind: workbook
    reason: "no loop rate given; seed 002's latency (§5.5.1) belongs to another system"
    paper: "not reported (detector used 'in real time')"

08_operator_localisation:
  oks_ap_2d:
    seed: "001"
    source: "§2"
    kind: workbook
    reason: "defines OKS AP and gives no figure"
    paper: "not reported"
    target: ">= 0.90"
    target_from: "issue 37"
  oks_ap_2d_multiview:
    seed: "001"
    source: "§3.3, §4"
    kind: workbook
    reason: "the 2D keypoints reprojected from the four cameras' triangulated points, which a multi-camera rig has; the seed claims poses restored from several views and gives no figure. The issue's bar is read on the detector's oks_ap_2d"
    paper: "not reported"
  pdj_005:
    seed: "001"
    source: "§2"
    kind: workbook
    reason: "defines PDJ and gives no figure"
    paper: "not reported"
  pckh_05:
    seed: "001"
    source: "§2"
    kind: workbook
    reason: "defines PCK and PCKh and gives no figure"
    paper: "not reported"
  mpjpe_mm_4cams:
    seed: "001"
    source: "§3.3"
    kind: workbook
    reason: "describes the mapping into the robot frame, no 3D error"
    paper: "not reported"
    target: "<= 30"
    target_from: "issue 37"
  mpjpe_mm_2cams:
    seed: "001"
    source: "§3.3"
    kind: workbook
    reason: "no 3D error"
    paper: "not reported"
    target: "<= 50"
    target_from: "issue 37"
  mpjpe_mm_occluded:
    seed: "001"
    source: "§4"
    kind: workbook
    reason: "claims the pose is restored from a subset of keypoints or overlapping bodies, without a figure"
    paper: "not reported"
  safety_missed_alarms:
    seed: "001"
    source: "§5"
    kind: workbook
    reason: "hazard detection is the seed's stated next step; ours an extension"
    paper: "not reported"
    target: "== 0"
    target_from: "issue 37"
  safety_false_alarm_rate:
    seed: "001"
    source: "§5"
    kind: workbook
    reason: "an extension beyond the seed"
    paper: "not reported"
    target: "<= 0.05"
    target_from: "issue 37"
  safety_latency_frames_mean:
    seed: "001"
    source: "§5"
    kind: workbook
    reason: "an extension beyond the seed"
    paper: "not reported"
  pipeline_fps:
    seed: "001"
    source: "§4"
    kind: workbook
    reason: "no processing rate given"
    paper: "not reported"
    target: ">= 10"
    target_from: "issue 37"

09_keypoint_discovery:
  segm_ap:
    seed: "003"
    source: "Table 3"
    kind: context
    reason: "the same COCOeval quantity, but real shoe photos, larger images and a Mask R-CNN fine-tuned from ImageNet weights; ours rendered objects and a segmenter trained from scratch for a fixed step count"
    paper: "0.846"
    target: ">= 0.85"
    target_from: "issue 38"
  bbox_ap:
    seed: "003"
    source: "Table 2"
    kind: context
    reason: "as segm_ap"
    paper: "0.844"
    target: ">= 0.85"
    target_from: "issue 38"
  rel_rot_err_deg_median:
    seed: "003"
    source: "Table 6"
    kind: context
    reason: "the seed's figure is a mean pose loss on its validation pairs (0.2084, about 12 deg); ours the median rotation error on held-out rendered pairs"
    paper: "pose loss 0.2084"
    target: "<= 10"
    target_from: "issue 38"
  rel_rot_err_deg_median_baseline:
    seed: "003"
    source: "§4"
    kind: workbook
    reason: "the seed has no classical baseline; ours ORB + depth + RANSAC on the same pairs"
    paper: "not reported"
  distinct_keypoints:
    seed: "003"
    source: "§4.3, Fig. 13, Table 5"
    kind: context
    reason: "the seed judged distinctness by eye; ours counts keypoints more than a distance apart"
    paper: "10 with the separation loss"
    target: "== 10"
    target_from: "issue 38"
  distinct_keypoints_without_sep:
    seed: "003"
    source: "§4.3, Fig. 13"
    kind: context
    reason: "judged by eye in the seed"
    paper: "3 without the separation loss"
  depth_loss_final_with:
    seed: "003"
    source: "Table 4"
    kind: context
    reason: "the seed's units are its own world units"
    paper: "0 at 5K iterations"
  depth_loss_final_without:
    seed: "003"
    source: "Table 4"
    kind: context
    reason: "the seed's units are its own world units"
    paper: "1.89E+08 at 5K iterations"
  segm_ap_small:
    seed: "003"
    source: "Table 3"
    kind: context
    reason: "COCOeval's AP on small instances, the size class of most of our 96-px composites; the seed's are real photos and a Mask R-CNN fine-tuned from ImageNet weights"
    paper: "0.145"
  bbox_ap_small:
    seed: "003"
    source: "Table 2"
    kind: context
    reason: "as segm_ap_small"
    paper: "0.256"
  val_pose_loss_table8:
    seed: "003"
    source: "Table 6"
    kind: context
    reason: "the same angular pose loss with 0.01 noise on validation pairs, but after the workbook's fixed kp_steps (1600 in the default profile) against the seed's 200K iterations, on rendered objects"
    paper: "0.2084"
  depth_loss_early_with:
    seed: "003"
    source: "Table 4"
    kind: context
    reason: "early in training (the seed's column: 250 iterations); the seed's depth units are its own"
    paper: "206.8 at 250 iterations"
  depth_loss_early_without:
    seed: "003"
    source: "Table 4"
    kind: context
    reason: "as depth_loss_early_with"
    paper: "4.99E+05 at 250 iterations"
