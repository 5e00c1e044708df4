# Parameter schema of every notebook: key -> type, range or choices, doc.
# Types: int, float, bool, str, path, int_list, float_list (lists as "1, 2, 3" strings).
# Rules a doc states are fields beside it (kpwork.params checks them before a kernel starts):
# finite: false (allow .inf/.nan), multiple_of, length, contains, lt/le/gt/ge (a number or
# another key), scaled_multiple_of: {by: key, of: n, when: {key: value}}.
# tests/test_params.py checks that each params/<profile>/<stem>.yaml and the tagged
# parameters cell of notebooks/<stem>.ipynb have exactly these keys.

01_camera_calibration:
  seed: {type: int, min: 0, doc: "seed of every random draw in the stage"}
  out_dir: {type: path, doc: "folder for camera.json, camera_true.json, stereo.json"}
  image_width_px: {type: int, min: 16, max: 8192, doc: "image width"}
  image_height_px: {type: int, min: 16, max: 8192, doc: "image height"}
  fx_px: {type: float, min: 1.0, doc: "true focal length x (seed 002 eq. 4.7 at half scale)"}
  fy_px: {type: float, min: 1.0, doc: "true focal length y"}
  cx_px: {type: float, doc: "true principal point x (pixel-centre convention)"}
  cy_px: {type: float, doc: "true principal point y"}
  k1: {type: float, min: -1.0, max: 1.0, doc: "true radial distortion k1"}
  k2: {type: float, min: -1.0, max: 1.0, doc: "true radial distortion k2"}
  p1: {type: float, min: -0.05, max: 0.05, doc: "true tangential distortion p1"}
  p2: {type: float, min: -0.05, max: 0.05, doc: "true tangential distortion p2"}
  k3: {type: float, min: -1.0, max: 1.0, doc: "true radial distortion k3"}
  supersample: {type: int, choices: [1, 3, 5], doc: "render at this odd factor and average down"}
  image_noise_std: {type: float, min: 0.0, max: 50.0, doc: "Gaussian sensor noise, grey levels"}
  fix_k3: {type: bool, doc: "hold k3 at zero in calibrateCamera"}
  charuco_squares_x: {type: int, min: 3, max: 30, doc: "ChArUco squares along x"}
  charuco_squares_y: {type: int, min: 3, max: 30, doc: "ChArUco squares along y"}
  charuco_square_m: {type: float, min: 0.001, max: 1.0, doc: "ChArUco square side"}
  charuco_marker_m: {type: float, min: 0.001, max: 1.0, lt: charuco_square_m, doc: "ChArUco marker side"}
  checker_cols: {type: int, min: 3, max: 30, doc: "checkerboard inner corners along x"}
  checker_rows: {type: int, min: 3, max: 30, doc: "checkerboard inner corners along y"}
  checker_square_m: {type: float, min: 0.001, max: 1.0, doc: "checkerboard square side"}
  n_views: {type: int, min: 3, max: 500, doc: "board views for mono calibration"}
  min_views: {type: int, min: 3, max: 500, le: n_views, doc: "fewer usable views stop the calibration"}
  view_distance_min_m: {type: float, min: 0.05, max: 20.0, lt: view_distance_max_m, doc: "nearest board distance"}
  view_distance_max_m: {type: float, min: 0.05, max: 20.0, doc: "farthest board distance"}
  max_tilt_deg: {type: float, min: 0.0, max: 80.0, doc: "largest board tilt from fronto-parallel"}
  views_ladder: {type: int_list, min: 3, doc: "numbers of views for the error-vs-views study"}
  noise_ladder_px: {type: float_list, min: 0.0, max: 20.0, doc: "corner noise levels for the study"}
  study_repeats: {type: int, min: 1, max: 100, doc: "random subsets / noise draws per study point"}
  stereo_baseline_m: {type: float, min: 0.01, max: 2.0, doc: "true stereo baseline along x"}
  stereo_toe_in_deg: {type: float, min: 0.0, max: 30.0, doc: "camera 1 rotated towards camera 0"}
  stereo_focal_scale: {type: float, min: 0.5, max: 2.0, doc: "camera 1 focal / camera 0 focal"}
  stereo_n_views: {type: int, min: 3, max: 500, doc: "board views seen by both cameras"}
  stereo_distance_min_m: {type: float, min: 0.05, max: 20.0, lt: stereo_distance_max_m, doc: "nearest stereo board"}
  stereo_distance_max_m: {type: float, min: 0.05, max: 20.0, doc: "farthest stereo board"}
  triang_n_points: {type: int, min: 1, max: 100000, doc: "random 3D points per noise level"}
  triang_depth_min_m: {type: float, min: 0.05, max: 50.0, lt: triang_depth_max_m, doc: "nearest triangulated point"}
  triang_depth_max_m: {type: float, min: 0.05, max: 50.0, doc: "farthest triangulated point"}
  triang_noise_ladder_px: {type: float_list, min: 0.0, max: 50.0, doc: "pixel noise levels"}
  cam_eye_x_m: {type: float, doc: "camera position in the robot base frame, x"}
  cam_eye_y_m: {type: float, doc: "camera position in the robot base frame, y"}
  cam_eye_z_m: {type: float, doc: "camera position in the robot base frame, z"}
  cam_target_x_m: {type: float, doc: "point the camera looks at, base frame, x"}
  cam_target_y_m: {type: float, doc: "point the camera looks at, base frame, y"}
  cam_target_z_m: {type: float, doc: "point the camera looks at, base frame, z"}
  ext_n_placements: {type: int, min: 1, max: 100, doc: "board placements at known base poses"}
  ext_squares_x: {type: int, min: 3, max: 30, doc: "extrinsics ChArUco squares along x"}
  ext_squares_y: {type: int, min: 3, max: 30, doc: "extrinsics ChArUco squares along y"}
  ext_square_m: {type: float, min: 0.001, max: 1.0, doc: "extrinsics ChArUco square side"}
  ext_marker_m: {type: float, min: 0.001, max: 1.0, lt: ext_square_m, doc: "extrinsics ChArUco marker side"}
  ext_distance_min_m: {type: float, min: 0.05, max: 20.0, lt: ext_distance_max_m, doc: "nearest extrinsics board"}
  ext_distance_max_m: {type: float, min: 0.05, max: 20.0, doc: "farthest extrinsics board"}
  photo_n_views: {type: int, min: 3, max: 1000, doc: "views of the photo-like study (rendered checkerboard views, degraded as photographs: kpwork.photo_fidelity)"}
  photo_blur_sigma_px: {type: float, min: 0.0, max: 10.0, doc: "photo-like defocus blur (Gaussian sigma, px)"}
  photo_vignette: {type: float, min: 0.0, max: 0.9, doc: "photo-like vignetting: brightness 1 - vignette r^2, r = 1 at the corners"}
  photo_noise_dn: {type: float, min: 0.0, max: 50.0, doc: "photo-like sensor noise (grey levels)"}
  photo_jpeg_quality: {type: int, min: 0, max: 100, doc: "photo-like JPEG quality (0: none)"}
  photo_detector: {type: str, choices: [classic, classic11, sb], doc: "the checkerboard detector of real photos: OpenCV's classic pipeline (sub-pixel window fitted to the corner spacing), with OpenCV's fixed 11 px window, or findChessboardCornersSB"}
  images_dir: {type: str, doc: "a folder or glob of real photos of a board to calibrate (empty: none); the result goes to out_dir/photo_camera.json, the rendered study's cameras stay what later stages read"}
  photo_board: {type: str, doc: "the board in images_dir: checkerboard:COLSxROWS:SQUARE_M or charuco:SXxSY:SQUARE_M:MARKER_M[:DICT] (inner corners for a checkerboard)"}

06_solvepnp_failure:
  seed: {type: int, min: 0, doc: "seed of every random draw in the stage"}
  image_width_px: {type: int, min: 16, max: 8192, doc: "C920 image width (seed 004: 960)"}
  image_height_px: {type: int, min: 16, max: 8192, doc: "C920 image height (seed 004: 720)"}
  fx_px: {type: float, min: 1.0, doc: "true focal length x at 960x720"}
  fy_px: {type: float, min: 1.0, doc: "true focal length y"}
  cx_px: {type: float, doc: "true principal point x (pixel-centre convention)"}
  cy_px: {type: float, doc: "true principal point y"}
  k1: {type: float, min: -1.0, max: 1.0, doc: "true radial distortion k1"}
  k2: {type: float, min: -1.0, max: 1.0, doc: "true radial distortion k2"}
  p1: {type: float, min: -0.05, max: 0.05, doc: "true tangential distortion p1"}
  p2: {type: float, min: -0.05, max: 0.05, doc: "true tangential distortion p2"}
  k3: {type: float, min: -1.0, max: 1.0, doc: "true radial distortion k3"}
  board_w_m: {type: float, min: 0.02, max: 2.0, doc: "board width (seed 004: about 20 cm)"}
  board_h_m: {type: float, min: 0.02, max: 2.0, doc: "board height (about 15 cm)"}
  logo_w_m: {type: float, min: 0.005, max: 1.0, doc: "logo width (about 9 cm)"}
  logo_h_m: {type: float, min: 0.005, max: 1.0, doc: "logo height (about 3 cm)"}
  board_top_m: {type: float, min: 0.05, max: 3.0, doc: "height of the board's top edge above the floor"}
  raised_logo: {type: int, min: -1, max: 2, doc: "logo raised off the board (1: upper right, as seed 004; -1: none)"}
  raise_m: {type: float, min: 0.0, max: 0.3, doc: "how far the raised logo stands off the board"}
  cam_height_m: {type: float, min: 0.05, max: 3.0, doc: "camera height on the base"}
  cam_pitch_deg: {type: float, min: -45.0, max: 45.0, doc: "camera tilt up on the base"}
  loc_lateral_m: {type: float_list, min: -3.0, max: 3.0, length: 6, doc: "lateral x of dock, amcl, left_close, left_far, right_close, right_far"}
  loc_range_m: {type: float_list, min: 0.1, max: 5.0, length: 6, doc: "range of the six locations"}
  loc_yaw_offset_deg: {type: float_list, min: -45.0, max: 45.0, length: 6, doc: "yaw of the six locations beyond facing the board centre"}
  images_per_location: {type: int, min: 1, max: 200, doc: "rendered images per location (seed 004: 15)"}
  jitter_m: {type: float, min: 0.0, max: 0.1, doc: "std of the base position between images at a location"}
  jitter_deg: {type: float, min: 0.0, max: 10.0, doc: "std of the base yaw between images"}
  detector_noise_px: {type: float, min: 0.0, max: 20.0, doc: "box-corner noise of the reproduction (seed 004: 1-4 px)"}
  draws_per_image: {type: int, min: 1, max: 100, doc: "detector-noise draws per rendered image in the cause tables"}
  raise_ladder_m: {type: float_list, min: 0.0, max: 0.3, doc: "raise heights for the coplanarity study"}
  study_draws: {type: int, min: 1, max: 10000, doc: "noise draws per location in projected-point studies"}
  distance_ladder_m: {type: float_list, min: 0.1, max: 5.0, doc: "frontal distances of the conditioning study"}
  noise_ladder_px: {type: float_list, min: 0.1, max: 20.0, doc: "pixel noise levels of the conditioning study"}
  scale_ladder: {type: float_list, min: 0.1, max: 10.0, doc: "target scale factors of the conditioning study"}
  autofocus_focal_rel: {type: float, min: -0.2, max: 0.2, doc: "focal change an autofocus step causes (relative)"}
  recal_focal_rel: {type: float, min: -0.2, max: 0.2, doc: "focal error of the first calibration (relative)"}
  recal_k1_delta: {type: float, min: -1.0, max: 1.0, doc: "k1 error of the first calibration"}
  pp_offset_px: {type: float, min: -100.0, max: 100.0, doc: "principal-point error of the first calibration"}
  colmap_max_error_px: {type: float, min: 0.1, max: 100.0, doc: "pycolmap RANSAC inlier threshold"}
  mc_trials: {type: int, min: 1, max: 1000000, doc: "Monte-Carlo trials per point kind for the flip rate (issue: >= 1000)"}
  mc_noise_min_px: {type: float, min: 0.0, max: 20.0, le: mc_noise_max_px, doc: "smallest Monte-Carlo noise"}
  mc_noise_max_px: {type: float, min: 0.0, max: 20.0, doc: "largest Monte-Carlo noise"}
  mc_range_min_m: {type: float, min: 0.1, max: 5.0, le: mc_range_max_m, doc: "nearest Monte-Carlo base pose"}
  mc_range_max_m: {type: float, min: 0.1, max: 5.0, doc: "farthest Monte-Carlo base pose"}
  mc_lateral_frac: {type: float, min: 0.0, max: 1.0, doc: "Monte-Carlo lateral offset up to this fraction of the range"}
  mc_yaw_jitter_deg: {type: float, min: 0.0, max: 30.0, doc: "Monte-Carlo yaw std about facing the board"}
  crlb_trials: {type: int, min: 2, max: 100000, doc: "noise draws per pose for RMSE / Cramer-Rao"}
  rec_target: {type: str, choices: [raised, coplanar], doc: "target of the recommended pipeline"}
  rec_points: {type: str, choices: [corners, box], doc: "image points of the recommended pipeline"}
  fig2_sweep_draws: {type: int, min: 1, max: 10000, doc: "draws of the six locations in the Fig. 2 pattern sweep (the first at loc_lateral_m / loc_range_m)"}
  fig2_sweep_images: {type: int, min: 1, max: 200, doc: "images per location and draw in the Fig. 2 pattern sweep"}
  fig2_input_px: {type: int, min: 16, max: 8192, doc: "side of the detector's square input (seed 004 §3: 512)"}
  fig2_base_offset_m: {type: float, min: 0.0, max: 1.0, doc: "camera ahead of the base origin where the truth was noted (the base-truth cause)"}
  fig2_heading_max_deg: {type: float, min: 0.0, max: 25.0, doc: "heading offsets of the sweep, uniform within +- this (the heading cause)"}
  fig2_min_rate: {type: float, min: 0.0, max: 1.0, doc: "share of the sweep's draws in which an item must hold to count as reproduced"}

02_synthetic_pairs:
  seed: {type: int, min: 0, doc: "seed of every random draw (configurations, lights, noise)"}
  camera_dir: {type: path, doc: "stage-01 output: camera_true.json renders, camera.json labels"}
  out_root: {type: path, doc: "datasets are written to <out_root>/<robot>/"}
  robots: {type: str_list, choices: [panda, excavator], doc: "datasets to generate"}
  workers: {type: int, min: 1, max: 64, doc: "render processes (one pybullet client each)"}
  overwrite: {type: bool, doc: "replace a dataset folder made with other params"}
  panda_n_train: {type: int, min: 0, doc: "Panda training pairs"}
  panda_n_val: {type: int, min: 0, doc: "Panda validation pairs"}
  panda_n_test: {type: int, min: 0, doc: "Panda test pairs (random configurations)"}
  panda_n_eval: {type: int, min: 0, doc: "seed 000's evaluation set: configurations spread over the workspace"}
  panda_n_trajectory: {type: int, min: 0, doc: "frames of one continuous Panda motion"}
  excavator_n_train: {type: int, min: 0, doc: "excavator training pairs"}
  excavator_n_val: {type: int, min: 0, doc: "excavator validation pairs"}
  excavator_n_test: {type: int, min: 0, doc: "excavator test pairs"}
  excavator_n_eval: {type: int, min: 0, doc: "excavator spread-out evaluation configurations"}
  excavator_n_trajectory: {type: int, min: 0, doc: "frames of one continuous excavator motion"}
  trajectory_waypoints: {type: int, min: 2, max: 100, doc: "random waypoints of the continuous motion"}
  label_supersample: {type: int, choices: [1, 3, 5], doc: "re-detect each found marker on a window rendered at this factor"}
  mask_scale: {type: float, min: 1.0, max: 4.0, doc: "inpainting mask = detected marker polygon scaled about its centre"}
  bb_size_px: {type: float, min: 1.0, max: 400.0, doc: "side of the per-keypoint box in the seed-000 JSON"}
  image_noise_std: {type: float, min: 0.0, max: 50.0, doc: "Gaussian sensor noise, grey levels (same draw on both images of a pair)"}
  randomize_light: {type: bool, doc: "random light direction, colour and coefficients per pair"}
  randomize_background: {type: bool, doc: "random uniform background colour per pair (seed 000: one uniform background)"}
  background_rgb: {type: int_list, min: 0, max: 255, length: 3, doc: "the uniform background colour"}
  min_side_px: {type: float, min: 1.0, doc: "markers at least this big count towards marker_detect_rate"}
  max_normal_deg: {type: float, min: 0.0, max: 90.0, doc: "... and whose normal is within this angle of the camera axis"}
  n_show: {type: int, min: 1, max: 64, doc: "pairs shown in the grid"}
  bench_pairs: {type: int, min: 1, max: 10000, doc: "pairs per robot of the timed benchmark (a throw-away dataset)"}

03_inpainting:
  seed: {type: int, min: 0, doc: "seed of patches, masks, initialisation and batches"}
  dataset_root: {type: path, doc: "stage-02 output: <dataset_root>/<robot>/"}
  robots: {type: str_list, choices: [panda, excavator], doc: "datasets to inpaint"}
  out_root: {type: path, doc: "inpainted datasets go to <out_root>/<robot>/<method>/"}
  model_path: {type: path, doc: "checkpoint of the learned inpainter"}
  methods: {type: str_list, choices: [telea, ns, learned], doc: "inpainting methods to run and compare"}
  net_width: {type: int, min: 4, max: 128, doc: "channels at full resolution (x2, x4 deeper)"}
  net_blocks: {type: int, min: 1, max: 18, doc: "FFC residual blocks at 1/4 resolution"}
  net_scale: {type: float, choices: [1.0, 0.5, 0.25], doc: "resolution the net fills at, as a fraction of the image's (windows area-downscaled, the fill upscaled back)"}
  crop_px: {type: int, min: 32, max: 512, doc: "training crop side; inference crops are at least this"}
  train_steps: {type: int, min: 1, doc: "optimiser steps (fewer if the time budget runs out)"}
  batch: {type: int, min: 1, max: 512, doc: "crops per step"}
  lr: {type: float, min: 0.000001, max: 1.0, doc: "peak learning rate (one-cycle schedule)"}
  grad_weight: {type: float, min: 0.0, max: 10.0, doc: "weight of the image-gradient L1 term"}
  train_threads: {type: int, min: 1, max: 256, doc: "torch threads while training (part of what the figures depend on: float sums' order)"}
  time_limit_s: {type: float, min: 1.0, doc: "a training still running after this many seconds stops the stage with an error and saves nothing (a guard; it never shortens a training)"}
  reuse_model: {type: bool, doc: "load the checkpoint at model_path instead of training when it was trained with these params on as many patches (an error names what differs)"}
  random_patches_per_image: {type: int, min: 0, max: 20, doc: "training patches at random robot pixels, besides one per marker"}
  real_mask_frac: {type: float, min: 0.0, max: 1.0, doc: "share of training samples masked by their own configuration's marker mask (the rest: random masks)"}
  exemplar: {type: bool, doc: "the net reads, beside the mask, an exemplar fill from the training split's clean renders (kpwork.exemplar; a training image's own render excluded) and learns to correct it"}
  max_train_images: {type: int, min: 1, doc: "clean training images read per robot"}
  telea_radius_px: {type: float, min: 1.0, max: 30.0, doc: "neighbourhood radius of cv2.inpaint"}
  ring_px: {type: int, min: 1, max: 32, doc: "width of the ring outside the mask where seams are scored"}
  eval_split: {type: str, choices: [train, val, test, eval, trajectory], doc: "split the methods are scored on"}
  workers: {type: int, min: 1, max: 64, doc: "processes that inpaint the datasets"}
  overwrite: {type: bool, doc: "replace inpainted datasets made from other inputs (e.g. a retrained model)"}
  bench_images: {type: int, min: 1, doc: "640x480 images timed for inpaint_images_per_s"}
  n_show: {type: int, min: 1, max: 32, doc: "images in the comparison grid"}
05_pose_recovery:
  seed: {type: int, min: 0, doc: "seed of every random draw in the stage"}
  calibration_dir: {type: path, doc: "stage 01 output: camera.json (calibrated) and camera_true.json"}
  fk_configs: {type: int, min: 1, max: 10000, doc: "random configurations for the FK-vs-pybullet check"}
  jacobian_configs: {type: int, min: 1, max: 10000, doc: "random configurations for the finite-difference check"}
  n_configs: {type: int, min: 2, max: 100000, doc: "in-view configurations per noise level"}
  margin_px: {type: float, min: 0.0, max: 200.0, doc: "keypoints at least this far inside the image"}
  noise_ladder_px: {type: float_list, min: 0.0, max: 50.0, contains: 1.0, doc: "pixel noise std levels (must hold 1.0)"}
  compare_noise_px: {type: float, min: 0.0, max: 50.0, doc: "noise of the method comparison"}
  init_perturb_deg: {type: float, min: 0.0, max: 90.0, doc: "std of the start's offset from the truth"}
  oks_k_px: {type: float, min: 0.01, max: 1000.0, doc: "OKS scale k of seed 002 §4.3.3.2"}
  huber_px: {type: float, min: 0.01, max: 1000.0, doc: "Huber loss scale"}
  cold_fail_deg: {type: float, min: 0.1, max: 180.0, doc: "a cold-start solve failed if a joint is off by more"}
  occlusion_configs: {type: int, min: 1, max: 100000, doc: "configurations per hidden keypoint"}
  excavator_base_yaw_rad: {type: float, min: -3.1416, max: 3.1416, doc: "excavator base yaw in the world (robots.yaml: -0.45)"}
  placement_yaws_rad: {type: float_list, min: -3.1416, max: 3.1416, doc: "base yaws of the placement study"}
  placement_configs: {type: int, min: 1, max: 100000, doc: "configurations per yaw in the placement study"}
  traj_frames: {type: int, min: 10, max: 100000, doc: "frames per trajectory"}
  traj_fs_hz: {type: float, min: 0.1, max: 1000.0, doc: "frame rate (seed 002: 5 Hz)"}
  traj_segment_s: {type: float, min: 0.1, max: 100.0, doc: "duration of one joint move"}
  traj_hold_s: {type: float, min: 0.0, max: 100.0, doc: "rest after each move"}
  traj_noise_px: {type: float, min: 0.0, max: 50.0, doc: "keypoint noise along trajectories"}
  filter_order: {type: int, min: 1, max: 8, doc: "Butterworth order (seed 002: 2)"}
  filter_cutoff_hz: {type: float, min: 0.01, max: 500.0, doc: "Butterworth cut-off (seed 002: 0.7 Hz)"}
  dataset_dir: {type: path, doc: "excavator dataset of stage 02 (its images' keypoints are used when it exists)"}
  dataset_split: {type: str, doc: "split of dataset_dir to evaluate"}
  detector_path: {type: path, doc: "trained keypoint detector of stage 04 (section skipped when absent)"}
  detector_image_kind: {type: str, choices: [clean, markers, inpainted], doc: "which images the detector reads"}
  detector_min_score: {type: float, min: 0.0, max: 1.0, doc: "keypoints scored below are invisible"}
  detector_passes: {type: str, choices: [checkpoint, no_wide, coarse_only], doc: "hole-mode pass schedule: the checkpoint's, without the wide stage, or the coarse net alone (notebook 04's pass ablation)"}
  max_images: {type: int, min: 1, max: 100000, doc: "at most this many dataset images"}

04_train_keypoints:
  seed: {type: int, min: 0, doc: "seed of initialisation, batches and augmentation"}
  dataset_root: {type: path, doc: "stage-02 output: <dataset_root>/<robot>/"}
  inpainted_root: {type: path, doc: "stage-03 output: <inpainted_root>/<robot>/<method>/"}
  model_dir: {type: path, doc: "checkpoints detector_<robot>_<condition>.pt go here"}
  conditions: {type: str_list, choices: [markers, telea, ns, learned, clean], doc: "Panda training conditions (same network and budget each)"}
  excavator_conditions: {type: str_list, choices: [markers, telea, ns, learned, clean], doc: "excavator training conditions"}
  max_train_images: {type: int, min: 1, doc: "training images read per condition"}
  max_val_images: {type: int, min: 1, doc: "validation images scored during training"}
  coarse_scale: {type: float, min: 0.1, max: 1.0, doc: "input scale of the coarse stage"}
  coarse_width: {type: int, min: 4, max: 128, doc: "channels of the coarse net's first stage"}
  refine_width: {type: int, min: 4, max: 128, doc: "channels of the refinement net's first stage"}
  crop_px: {type: int, min: 16, max: 512, multiple_of: 8, scaled_multiple_of: {by: refine_scale, of: 32, when: {refine_mode: hole}}, doc: "side of the full-resolution refinement crops (multiple of 8; in hole mode times refine_scale a multiple of 32)"}
  coarse_steps: {type: int, min: 1, doc: "optimiser steps of the coarse stage"}
  refine_steps: {type: int, min: 1, doc: "optimiser steps of the refinement stage"}
  batch_coarse: {type: int, min: 1, max: 512, doc: "images per coarse step"}
  batch_refine: {type: int, min: 1, max: 2048, doc: "crops per refinement step"}
  lr: {type: float, min: 0.000001, max: 1.0, doc: "peak learning rate (one-cycle)"}
  coord_weight: {type: float, min: 0.0, max: 100.0, doc: "weight of the soft-argmax coordinate L1 (px)"}
  train_threads: {type: int, min: 1, max: 256, doc: "torch threads while training (part of what the figures depend on: float sums' order)"}
  train_workers: {type: int, min: 1, max: 64, doc: "trainings run at once, each in its own process on train_threads threads (the checkpoints do not depend on it)"}
  time_limit_s: {type: float, min: 1.0, doc: "a condition's training still running after this many seconds stops the stage with an error and saves nothing (a guard; it never shortens a training)"}
  verdict_conditions: {type: str_list, choices: [markers, telea, ns, learned, clean], doc: "conditions that only show a failure (markers, telea): trained for verdict_step_frac of the steps"}
  verdict_step_frac: {type: float, min: 0.01, max: 1.0, doc: "share of every stage's steps the verdict_conditions train"}
  oks_sigmas: {type: float_list, min: 0.0001, max: 1.0, doc: "per-keypoint COCO OKS sigmas (seed 002 edited them for its keypoints)"}
  distractors: {type: int, min: 0, max: 20, doc: "inpainted marker-sized blobs added away from the keypoints per training sample (0: none)"}
  fill_jitter: {type: float, min: 0.0, max: 1.0, doc: "chance per coarse training sample that the pixels under its inpainting mask are blurred or sharpened by a random amount (every condition; 0: never)"}
  fill_blur_px: {type: float, min: 0.05, max: 5.0, doc: "fill jitter's largest blur sigma, in coarse-input pixels"}
  fill_sharpen: {type: float, min: 0.0, max: 20.0, doc: "fill jitter's largest unsharp-masking amount (detail of a sigma-1 blur, added)"}
  coarse_coord_weight: {type: float, min: 0.0, max: 100.0, doc: "weight of an L1 loss (output cells) on the coarse net's decoded sub-cell position beside its focal loss (0: the focal loss alone)"}
  refine_mode: {type: str, choices: [plain, hole], doc: "plain: the refinement sees the whole crop; hole: a disc hiding every marker's footprint is blanked around each estimate (train and test)"}
  refine_head: {type: str, choices: [heatmap, regress], doc: "hole mode: heatmap soft-argmax, or regression of the offset from the crop centre"}
  refine_scale: {type: float, min: 0.1, max: 1.0, doc: "hole mode: the refinement crop is resized by this"}
  hole_rho_px: {type: float_list, min: 0.5, max: 64.0, doc: "hole mode: estimate error assumed by each refinement pass (training draws it log-uniformly in their range)"}
  wide_crop_px: {type: int, min: 0, max: 640, scaled_multiple_of: {by: wide_scale, of: 32, when: {refine_mode: hole}}, doc: "hole mode: side of the wide stage's crops (0: no wide stage between coarse and refinement)"}
  wide_scale: {type: float, min: 0.05, max: 1.0, doc: "hole mode: the wide crops are resized by this (times wide_crop_px a multiple of 32)"}
  wide_rho_px: {type: float_list, min: 0.5, max: 128.0, doc: "hole mode: estimate error assumed by each wide pass"}
  wide_steps: {type: int, min: 1, doc: "optimiser steps of the wide stage"}
  passes: {type: str, choices: [checkpoint, no_wide, coarse_only], doc: "pass schedule every evaluation and the speed figure use (kpwork.detector.apply_passes); the pass ablation measures the others"}
  reuse_models: {type: bool, doc: "load each checkpoint that exists instead of training, when it was trained with these params on exactly these images (else an error names what differs); a condition without one is trained"}
  infer_frames: {type: int, min: 1, doc: "frames timed for infer_ms_per_frame (batch 1, 640x480)"}
  n_show: {type: int, min: 1, max: 40, doc: "images in the prediction grids"}

07_control_simulation:
  seed: {type: int, min: 0, doc: "seed of every random draw in the stage"}
  calibration_dir: {type: path, doc: "stage 01 output: camera.json (calibrated) and camera_true.json"}
  detector_panda_path: {type: path, doc: "trained Panda keypoint detector (issue 5); projected truth + noise when missing"}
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
  vs_rate_hz: {type: float, min: 1.0, max: 200.0, doc: "camera frames (control steps) per second"}
  vs_horizon_s: {type: float, min: 1.0, max: 300.0, doc: "servoing time per target"}
  vs_dq_max_rad_s: {type: float, min: 0.01, max: 5.0, doc: "joint speed limit"}
  vs_joint_tau_s: {type: float, min: 0.001, max: 5.0, doc: "time constant of the joint velocity servo"}
  vs_explore_rad: {type: float, min: 0.001, max: 0.5, doc: "exploratory motion per joint for the initial Jacobian"}
  vs_update_step_rad: {type: float, min: 0.0, max: 1.0, doc: "joint motion over which each Jacobian secant is taken"}
  vs_estimator: {type: str, choices: [broyden, rls], doc: "online Jacobian estimator of the main runs"}
  vs_forgetting: {type: float, min: 0.5, max: 1.0, doc: "RLS forgetting factor"}
  vs_gain_ladder: {type: float_list, min: 0.01, max: 20.0, doc: "gains tried by the tuning rule (lowest rise time, overshoot <= vs_max_overshoot_pct)"}
  vs_max_overshoot_pct: {type: float, min: 0.0, max: 100.0, doc: "seed 000's tuning bound (5 %)"}
  vs_tune_targets: {type: int, min: 1, max: 100, doc: "targets the gain is tuned on (ground-truth features, separate draws)"}
  vs_rest_frames: {type: int, min: 1, max: 100, doc: "frames averaged while the robot rests (reference, start, explorations)"}
  vs_success_px: {type: float, min: 0.1, max: 50.0, doc: "success: RMS true feature error over the last second below this"}
  vs_repeats: {type: int, min: 2, max: 100, doc: "repeatability runs of one target (seed 000 Table II: 5)"}
  pid_targets: {type: int, min: 1, max: 1000, doc: "excavator point-to-point moves (seed 002: more than 20)"}
  pid_offset_rad: {type: float, min: 0.05, max: 2.0, doc: "start within this of the reference, per joint"}
  pid_noise_px: {type: float, min: 0.0, max: 20.0, doc: "keypoint noise of the fallback perception"}
  pid_min_score: {type: float, min: 0.0, max: 1.0, doc: "excavator PID: detector keypoints below this score are left out of the joint-angle solve"}
  pid_error_model_frames: {type: int, min: 0, max: 2000, doc: "excavator PID: rendered frames of their own draw (seed + 2) on which the perception's errors along and across each link are measured; the joint solve weights keypoints by them (pose.LinkErrorModel). 0: unweighted"}
  pid_latency_s: {type: float, min: 0.0, max: 10.0, doc: "vision latency (seed 002: about 1.33 s)"}
  pid_fs_hz: {type: float, min: 0.5, max: 100.0, doc: "estimates and controller ticks per second (eq. 5.2 designed at 5 Hz)"}
  pid_horizon_s: {type: float, min: 2.0, max: 600.0, doc: "time per move"}
  pid_limit_margin_rad: {type: float, min: 0.0, max: 10.0, doc: "a tracking solve beyond the joint limits by more than this is refused: solved again without its worst keypoint, else the last estimate is kept (pose.track_joint_angles)"}
  pid_stale_stop_s: {type: float, min: 0.0, max: 100.0, doc: "both PID variants send zero PWM once this long of delivered estimates came from frames with no fresh solve (a stale estimate must not drive the robot); 0: off, the thesis's loop"}
  pid_kp: {type: float_list, min: 0.0, max: 10000.0, length: 4, doc: "PWM per pid_gain_unit of error, per joint (seed 002: 180)"}
  pid_ki: {type: float_list, min: 0.0, max: 10000.0, length: 4, doc: "PWM/(rad s) per joint (seed 002: 0.5, 0.5, 0.5, 0.8)"}
  pid_kd: {type: float_list, min: 0.0, max: 10000.0, length: 4, doc: "PWM s/rad per joint (seed 002: 2)"}
  pid_gain_unit: {type: str, choices: [deg, rad], doc: "unit of the error seed 002's gains act on (deg: our reading of ch. 5, see notebook 07)"}
  pid_pwm_limit: {type: float, min: 1.0, max: 255.0, doc: "PID output limit (seed 002: 200)"}
  pid_tol_rad: {type: float, min: 0.0, max: 0.5, doc: "Algorithm 2's stop tolerance (0.05 rad)"}
  filter_order: {type: int, min: 1, max: 8, doc: "Butterworth order (eq. 5.2: 2)"}
  filter_cutoff_hz: {type: float, min: 0.01, max: 50.0, doc: "Butterworth cutoff (eq. 5.2: 0.7 Hz)"}
  motor_rate_per_pwm: {type: float, min: 1.0e-5, max: 1.0, doc: "plant: joint rate (rad/s) per PWM above the deadband (our assumption)"}
  motor_deadband_pwm: {type: float, min: 0.0, max: 200.0, doc: "plant: PWM below which a motor does not move (seed 002: below 50)"}
  backlash_rad: {type: float, min: 0.0, max: 0.5, doc: "plant: play between motor and joint (our assumption)"}
  model_rate_rel_err: {type: float, min: -0.9, max: 2.0, doc: "Smith predictor: relative error of its motor gain"}
  la_tol_rad: {type: float, min: 0.0, max: 0.5, doc: "latency-aware variant's stop tolerance"}
  la_deadband_pwm: {type: float, min: 0.0, max: 200.0, doc: "latency-aware variant: deadband it inverts (its belief)"}
  la_resume_rad: {type: float, min: 0.0, max: 0.5, doc: "latency-aware variant: a held joint is corrected (open loop, by its mean error) when that mean over la_resume_window_s, from estimates made after the stop, exceeds this"}
  la_resume_z: {type: float, min: 0.0, max: 10.0, doc: "latency-aware variant: a held joint is corrected only when its mean error also exceeds this many standard deviations of its estimate (the error model's covariance); 0: off"}
  la_abandon_past: {type: bool, doc: "latency-aware variant: a correction (open loop on the motor model) is abandoned, the joint held and judged again, once the Smith-predictor estimate on frames taken after it began puts the joint past the reference by more than the correction gate"}
  la_resume_window_s: {type: float, min: 0.0, max: 30.0, doc: "latency-aware variant: window of the correction test"}
  la_filter_cutoff_hz: {type: float, min: 0.0, max: 100.0, doc: "latency-aware variant: its own Butterworth cutoff (the Smith predictor compensates the filter's delay); 0 keeps filter_cutoff_hz"}
  pid_motor_rate_sweep: {type: float_list, min: 1.0e-5, max: 1.0, doc: "motor rates (rad/s per PWM) of the paper-algorithm sensitivity table"}
  pid_success_ee_cm: {type: float, min: 0.01, max: 100.0, doc: "success: final end-effector error at most this"}
  pid_stationary_deg: {type: float, min: 0.0, max: 90.0, doc: "success: every joint moves less than this over the last pid_hold_s"}
  pid_hold_s: {type: float, min: 0.1, max: 100.0, doc: "window of the stationarity test"}
  dock_starts: {type: int, min: 1, max: 1000, doc: "docking start poses (issue: 10)"}
  dock_range_min_m: {type: float, min: 0.3, max: 5.0, le: dock_range_max_m, doc: "nearest start range"}
  dock_range_max_m: {type: float, min: 0.3, max: 5.0, doc: "farthest start range"}
  dock_lateral_frac: {type: float, min: 0.0, max: 1.0, doc: "start lateral offset up to this fraction of the range"}
  dock_yaw_jitter_deg: {type: float, min: 0.0, max: 45.0, doc: "start yaw: facing the board plus this std"}
  dock_goal_range_m: {type: float, min: 0.2, max: 3.0, doc: "docking pose: this far in front of the board, centred, facing it"}
  k_rho: {type: float, gt: 0, doc: "polar controller gain (> 0)"}
  k_alpha: {type: float, gt: k_rho, doc: "polar controller gain (k_alpha - k_rho > 0)"}
  k_beta: {type: float, lt: 0, doc: "polar controller gain (< 0)"}
  dock_v_max_m_s: {type: float, min: 0.01, max: 3.0, doc: "speed limit"}
  dock_omega_max_rad_s: {type: float, min: 0.01, max: 10.0, doc: "turn-rate limit"}
  dock_rho_align_m: {type: float, min: 0.0, max: 1.0, doc: "switch to final alignment this close to the goal"}
  dock_control_hz: {type: float, min: 1.0, max: 200.0, doc: "controller rate"}
  dock_vision_hz: {type: float, min: 0.1, max: 100.0, doc: "rendered frames per second"}
  dock_horizon_s: {type: float, min: 1.0, max: 600.0, doc: "time limit of a docking run"}
  dock_noise_px: {type: float, min: 0.0, max: 20.0, doc: "noise added to both pipelines' image points"}
  dock_max_reproj_px: {type: float, min: 0.1, max: 100.0, doc: "a pose reprojecting worse than this (RMS) is discarded"}
  dock_max_lateral_sd_cm: {type: float, min: 0.01, max: 1000.0, doc: "a recommended pose whose lateral standard deviation (its covariance, first order) is larger is discarded (a gate against outliers; single frames at the docking starts have about 2 cm)"}
  dock_odom_noise_rel: {type: float, min: 0.0, max: 1.0, doc: "wheel slip (relative std) between vision frames"}
  dock_success_cm: {type: float, min: 0.01, max: 100.0, doc: "success: final position error at most this (issue: 1 cm)"}
  dock_success_deg: {type: float, min: 0.01, max: 90.0, doc: "success: final heading error at most this (issue: 1 deg)"}
  c920_fx_px: {type: float, min: 1.0, doc: "docking camera (as notebook 06) focal x at 960x720"}
  c920_fy_px: {type: float, min: 1.0, doc: "focal y"}
  c920_cx_px: {type: float, doc: "principal point x"}
  c920_cy_px: {type: float, doc: "principal point y"}
  c920_k1: {type: float, min: -1.0, max: 1.0, doc: "radial distortion k1"}
  c920_k2: {type: float, min: -1.0, max: 1.0, doc: "radial distortion k2"}
  c920_height_m: {type: float, min: 0.05, max: 3.0, doc: "camera height on the base"}
