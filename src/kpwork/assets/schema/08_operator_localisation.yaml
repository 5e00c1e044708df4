# Parameters of notebook 08_operator_localisation (types and rules: README.md beside this file).
seed: {type: int, min: 0, config: posenet.TrainConfig.seed, doc: "seed of every random draw in the stage"}
workers: {type: int, min: 1, max: 64, doc: "render worker processes"}
image_width_px: {type: int, min: 64, max: 4096, doc: "camera image width"}
image_height_px: {type: int, min: 48, max: 4096, doc: "camera image height"}
fx_px: {type: float, min: 10.0, doc: "nominal focal length (px)"}
k1: {type: float, min: -1.0, max: 1.0, doc: "nominal radial distortion k1"}
k2: {type: float, min: -1.0, max: 1.0, doc: "nominal radial distortion k2"}
intrinsics_spread: {type: float, min: 0.0, max: 0.2, doc: "relative spread of focal length, principal point (x 100 px) and k1 (x 3) between units"}
n_cams: {type: int, min: 2, max: 4, doc: "cameras of the rig (issue: 2-4)"}
cam_azimuths_deg: {type: float_list, min: -360.0, max: 360.0, doc: "azimuths of the rig cameras about the cell centre (the first n_cams)"}
cam_radius_m: {type: float, min: 1.0, max: 10.0, doc: "horizontal distance of the rig cameras from the cell centre"}
cam_height_m: {type: float, min: 0.3, max: 5.0, doc: "height of the rig cameras"}
cell_cx_m: {type: float, min: -3.0, max: 3.0, doc: "x of the cell centre in the robot base frame"}
target_z_m: {type: float, min: 0.0, max: 3.0, doc: "height the cameras look at"}
train_azimuth_gap_deg: {type: float, min: 0.0, max: 45.0, doc: "training cameras stay this far in azimuth from every rig camera (held-out views)"}
person_x_min_m: {type: float, min: -3.0, max: 3.0, le: person_x_max_m, doc: "people area in the base frame, x from"}
person_x_max_m: {type: float, min: -3.0, max: 3.0, doc: "people area, x to"}
person_y_min_m: {type: float, min: -3.0, max: 3.0, le: person_y_max_m, doc: "people area, y from"}
person_y_max_m: {type: float, min: -3.0, max: 3.0, doc: "people area, y to"}
p_second: {type: float, min: 0.0, max: 1.0, doc: "share of frames with a second person"}
train_p_second: {type: float, min: 0.0, max: 1.0, doc: "training renders: share of frames with a second person (more crops where another body overlaps)"}
train_clips: {type: str_list, doc: "motion clips of the training renders"}
train_p_mix: {type: float, min: 0.0, max: 1.0, doc: "training renders: chance that each limb of a person takes the pose of a random frame of a random training clip"}
train_jitter_deg: {type: float, min: 0.0, max: 45.0, doc: "training renders: standard deviation (deg, per axis) of a random turn of every ball joint"}
val_clips: {type: str_list, doc: "motion clips of the validation frames"}
test_clips: {type: str_list, doc: "held-out motion clips of the test frames"}
calib_views: {type: int, min: 3, max: 200, doc: "ChArUco views per camera for its intrinsics"}
calib_square_m: {type: float, min: 0.01, max: 0.5, doc: "square side of the intrinsics board (7 x 5 squares)"}
calib_near_m: {type: float, min: 0.1, max: 5.0, le: calib_far_m, doc: "nearest intrinsics board view"}
calib_far_m: {type: float, min: 0.1, max: 5.0, doc: "farthest intrinsics board view"}
calib_base_views: {type: int, min: 1, max: 50, doc: "views per camera of the large board at surveyed base-frame poses (extrinsics)"}
base_near_m: {type: float, min: 0.3, max: 10.0, le: base_far_m, doc: "nearest extrinsics board view (from the camera)"}
base_far_m: {type: float, min: 0.3, max: 10.0, doc: "farthest extrinsics board view"}
base_square_m: {type: float, min: 0.02, max: 1.0, doc: "square side of the extrinsics board (7 x 5 squares)"}
n_train_frames: {type: int, min: 1, max: 100000, doc: "training renders (one random held-in camera each)"}
n_val_frames: {type: int, min: 1, max: 10000, doc: "validation frames (all rig cameras, validation clips)"}
n_test_frames: {type: int, min: 1, max: 10000, doc: "test frames (all rig cameras, test clips)"}
crop_px: {type: int, min: 16, max: 256, multiple_of: 16, config: posenet_hr.NetConfig.size, doc: "side of the net's person crop"}
crop_pad: {type: float, min: 1.0, max: 3.0, config: posenet_hr.NetConfig.pad, doc: "crop side over the person box's longer side (1.1: a tenth of margin, less of a second body in the crop)"}
net_width: {type: int, min: 4, max: 128, config: posenet_hr.NetConfig.width, doc: "channels of the net's first stage"}
antialias: {type: bool, config: posenet_hr.NetConfig.antialias, doc: "low-pass the image before cutting a shrunk crop (posenet_hr.crop)"}
train_steps: {type: int, min: 1, max: 1000000, config: posenet.TrainConfig.steps, doc: "training steps (fixed: the training ends there)"}
batch_size: {type: int, min: 1, max: 1024, config: posenet.TrainConfig.batch, doc: "crops per step"}
lr: {type: float, min: 1.0e-6, max: 1.0, config: posenet.TrainConfig.lr, doc: "peak learning rate of the one-cycle schedule"}
sigma_cells: {type: float, min: 0.3, max: 5.0, config: posenet.TrainConfig.sigma_cells, doc: "heatmap Gaussian sigma (heatmap cells, stride 2)"}
train_threads: {type: int, min: 1, max: 64, config: posenet.TrainConfig.threads, doc: "torch threads of the training (a parameter of the result)"}
train_time_limit_s: {type: float, min: 1.0, config: posenet.TrainConfig.time_limit_s, doc: "guard: a training still running after this stops the stage"}
score_ladder: {type: float_list, min: 0.0, max: 1.0, doc: "score thresholds of the robust triangulation (detections below are not triangulated), chosen on validation with the reprojection threshold"}
reproj_ladder_px: {type: float_list, min: 0.1, max: 100000.0, doc: "reprojection thresholds of the robust triangulation, chosen on validation"}
heatmap_peaks: {type: int, min: 1, max: 8, doc: "local maxima of each heat map the robust triangulation chooses among by their agreement in 3D (1: the strongest only)"}
noise_ladder_px: {type: float_list, min: 0.0, max: 50.0, doc: "pixel noise levels of the triangulation study"}
iso_v_h_mps: {type: float, min: 0.0, max: 5.0, doc: "ISO/TS 15066 v_h: operator speed (ISO 13855: 1.6 m/s)"}
iso_v_r_mps: {type: float, min: 0.0, max: 5.0, doc: "v_r: robot speed towards the operator"}
iso_t_r_s: {type: float, min: 0.0, max: 5.0, doc: "T_r: reaction time of the system"}
iso_t_s_s: {type: float, min: 0.0, max: 5.0, doc: "T_s: stopping time of the robot"}
iso_stop_m: {type: float, min: 0.0, max: 5.0, doc: "S_s: stopping distance of the robot"}
iso_intrusion_m: {type: float, min: 0.0, max: 2.0, doc: "C: intrusion distance"}
iso_z_r_m: {type: float, min: 0.0, max: 1.0, doc: "Z_r: robot position uncertainty"}
z_d_quantile: {type: float, min: 0.5, max: 1.0, doc: "Z_d (sensing uncertainty) is this quantile of the monitor's distance excess on validation"}
z_d_near_m: {type: float, min: 0.1, max: 10.0, doc: "validation people nearer than this to the robot set Z_d"}
monitor_limb_radius_m: {type: float, min: 0.0, max: 0.5, doc: "capsule radius of limbs, shoulders and hips"}
monitor_torso_radius_m: {type: float, min: 0.0, max: 0.5, doc: "capsule radius of the torso"}
monitor_head_radius_m: {type: float, min: 0.0, max: 0.5, doc: "sphere radius of the head"}
n_approaches: {type: int, min: 2, max: 10000, doc: "scripted approaches (half cross S_p; issue: >= 50)"}
approach_fps: {type: float, min: 1.0, max: 100.0, doc: "frame rate of the approaches"}
approach_start_m: {type: float, min: 0.5, max: 5.0, doc: "start distance of the person's root from the robot base"}
approach_speed_mps: {type: float, min: 0.1, max: 3.0, doc: "walking speed of the approaches"}
approach_hold_frames: {type: int, min: 0, max: 100, doc: "frames the person stands at the closest point"}
approach_band_m: {type: float, min: 0.0, max: 1.0, doc: "approaches whose closest true distance is within this of S_p are redrawn"}
timing_frames: {type: int, min: 1, max: 10000, doc: "test frames the pipeline speed is timed on"}
