# Notebook 01, paper profile (more views and draws; slower). Keys and ranges: src/kpwork/assets/params_schema.yaml
seed: 0
out_dir: data/calibration/paper
image_width_px: 640
image_height_px: 480
# seed 002 eq. 4.7 (1280x720): fx 918.6686, fy 918.4182, cx 639.3897, cy 361.0150, halved
# about pixel centres and with cy's offset from the centre kept proportionally at 480 rows
fx_px: 459.3343
fy_px: 459.2091
cx_px: 319.4449
cy_px: 240.2575
k1: -0.06
k2: 0.08
p1: 0.0008
p2: -0.0005
k3: 0.0
supersample: 5
image_noise_std: 2.0
fix_k3: true
charuco_squares_x: 12
charuco_squares_y: 9
charuco_square_m: 0.025
charuco_marker_m: 0.015
checker_cols: 9
checker_rows: 6
checker_square_m: 0.03
n_views: 80
min_views: 6
view_distance_min_m: 0.3
view_distance_max_m: 0.5
max_tilt_deg: 50.0
views_ladder: [6, 10, 15, 20, 30, 40, 60, 80]
noise_ladder_px: [0, 0.1, 0.25, 0.5, 1.0]
study_repeats: 10
stereo_baseline_m: 0.12
stereo_toe_in_deg: 4.0
stereo_focal_scale: 1.01
stereo_n_views: 50
stereo_distance_min_m: 0.35
stereo_distance_max_m: 0.6
triang_n_points: 2000
triang_depth_min_m: 0.5
triang_depth_max_m: 1.5
triang_noise_ladder_px: [0, 0.5, 1, 2, 3, 5]
cam_eye_x_m: 0.0
cam_eye_y_m: -1.3
cam_eye_z_m: 0.5
cam_target_x_m: 0.0
cam_target_y_m: 0.0
cam_target_z_m: 0.45
ext_n_placements: 12
ext_squares_x: 8
ext_squares_y: 6
ext_square_m: 0.05
ext_marker_m: 0.03
ext_distance_min_m: 0.7
ext_distance_max_m: 1.3
photo_n_views: 40
photo_blur_sigma_px: 0.8
photo_vignette: 0.35
photo_noise_dn: 3.0
photo_jpeg_quality: 75
photo_detector: classic
images_dir: ""  # e.g. "photos/*.png": calibrate your own camera's board photos
photo_board: "checkerboard:9x6:0.025"
