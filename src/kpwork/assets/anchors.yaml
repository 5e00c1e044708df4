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
