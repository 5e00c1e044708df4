# Parameters of notebook 01_camera_calibration (types and rules: README.md beside this file).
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
photo_blur_sigma_px: {type: float, min: 0.0, max: 10.0, config: photo_fidelity.Degradation.blur_sigma_px, doc: "photo-like defocus blur (Gaussian sigma, px)"}
photo_vignette: {type: float, min: 0.0, max: 0.9, config: photo_fidelity.Degradation.vignette, doc: "photo-like vignetting: brightness 1 - vignette r^2, r = 1 at the corners"}
photo_noise_dn: {type: float, min: 0.0, max: 50.0, config: photo_fidelity.Degradation.noise_dn, doc: "photo-like sensor noise (grey levels)"}
photo_jpeg_quality: {type: int, min: 0, max: 100, config: photo_fidelity.Degradation.jpeg_quality, doc: "photo-like JPEG quality (0: none)"}
photo_detector: {type: str, choices: [classic, classic11, sb], doc: "the checkerboard detector of real photos: OpenCV's classic pipeline (sub-pixel window fitted to the corner spacing), with OpenCV's fixed 11 px window, or findChessboardCornersSB"}
images_dir: {type: str, doc: "a folder or glob of real photos of a board to calibrate (empty: none); the result goes to out_dir/photo_camera.json, the rendered study's cameras stay what later stages read"}
photo_board: {type: str, doc: "the board in images_dir: checkerboard:COLSxROWS:SQUARE_M or charuco:SXxSY:SQUARE_M:MARKER_M[:DICT] (inner corners for a checkerboard)"}
