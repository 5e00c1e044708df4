# Parameter schema of every notebook: key -> type, range or choices, doc.
# Types: int, float, bool, str, path, int_list, float_list (lists as "1, 2, 3" strings).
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
  charuco_marker_m: {type: float, min: 0.001, max: 1.0, doc: "ChArUco marker side"}
  checker_cols: {type: int, min: 3, max: 30, doc: "checkerboard inner corners along x"}
  checker_rows: {type: int, min: 3, max: 30, doc: "checkerboard inner corners along y"}
  checker_square_m: {type: float, min: 0.001, max: 1.0, doc: "checkerboard square side"}
  n_views: {type: int, min: 3, max: 500, doc: "board views for mono calibration"}
  min_views: {type: int, min: 3, max: 500, doc: "fewer usable views stop the calibration"}
  view_distance_min_m: {type: float, min: 0.05, max: 20.0, doc: "nearest board distance"}
  view_distance_max_m: {type: float, min: 0.05, max: 20.0, doc: "farthest board distance"}
  max_tilt_deg: {type: float, min: 0.0, max: 80.0, doc: "largest board tilt from fronto-parallel"}
  views_ladder: {type: int_list, min: 3, doc: "numbers of views for the error-vs-views study"}
  noise_ladder_px: {type: float_list, min: 0.0, max: 20.0, doc: "corner noise levels for the study"}
  study_repeats: {type: int, min: 1, max: 100, doc: "random subsets / noise draws per study point"}
  stereo_baseline_m: {type: float, min: 0.01, max: 2.0, doc: "true stereo baseline along x"}
  stereo_toe_in_deg: {type: float, min: 0.0, max: 30.0, doc: "camera 1 rotated towards camera 0"}
  stereo_focal_scale: {type: float, min: 0.5, max: 2.0, doc: "camera 1 focal / camera 0 focal"}
  stereo_n_views: {type: int, min: 3, max: 500, doc: "board views seen by both cameras"}
  stereo_distance_min_m: {type: float, min: 0.05, max: 20.0, doc: "nearest stereo board"}
  stereo_distance_max_m: {type: float, min: 0.05, max: 20.0, doc: "farthest stereo board"}
  triang_n_points: {type: int, min: 1, max: 100000, doc: "random 3D points per noise level"}
  triang_depth_min_m: {type: float, min: 0.05, max: 50.0, doc: "nearest triangulated point"}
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
  ext_marker_m: {type: float, min: 0.001, max: 1.0, doc: "extrinsics ChArUco marker side"}
  ext_distance_min_m: {type: float, min: 0.05, max: 20.0, doc: "nearest extrinsics board"}
  ext_distance_max_m: {type: float, min: 0.05, max: 20.0, doc: "farthest extrinsics board"}

05_pose_recovery:
  seed: {type: int, min: 0, doc: "seed of every random draw in the stage"}
  calibration_dir: {type: path, doc: "stage 01 output: camera.json (calibrated) and camera_true.json"}
  fk_configs: {type: int, min: 1, max: 10000, doc: "random configurations for the FK-vs-pybullet check"}
  jacobian_configs: {type: int, min: 1, max: 10000, doc: "random configurations for the finite-difference check"}
  n_configs: {type: int, min: 2, max: 100000, doc: "in-view configurations per noise level"}
  margin_px: {type: float, min: 0.0, max: 200.0, doc: "keypoints at least this far inside the image"}
  noise_ladder_px: {type: float_list, min: 0.0, max: 50.0, doc: "pixel noise std levels (must hold 1.0)"}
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
  max_images: {type: int, min: 1, max: 100000, doc: "at most this many dataset images"}
