# Notebook 08, paper profile: larger sets and a longer training. Keys and ranges: src/kpwork/assets/schema/08_operator_localisation.yaml
seed: 0
workers: 2
image_width_px: 320
image_height_px: 240
fx_px: 250.0
k1: -0.12
k2: 0.02
intrinsics_spread: 0.03
n_cams: 4
cam_azimuths_deg: [25, 115, 205, 295]
cam_radius_m: 3.0
cam_height_m: 2.2
cell_cx_m: 0.9
target_z_m: 0.8
train_azimuth_gap_deg: 20.0
person_x_min_m: 0.6
person_x_max_m: 1.9
person_y_min_m: -1.2
person_y_max_m: 1.2
p_second: 0.4
train_p_second: 0.8
train_clips: [walk, run, jump, punch, dance_a, spin, cartwheel]
train_p_mix: 0.8
train_jitter_deg: 15.0
val_clips: [kick]
test_clips: [dance_b, spinkick]
calib_views: 30
calib_square_m: 0.06
calib_near_m: 0.45
calib_far_m: 0.9
calib_base_views: 8
base_near_m: 1.5
base_far_m: 3.0
base_square_m: 0.2
n_train_frames: 4000
n_val_frames: 60
n_test_frames: 150
crop_px: 128
crop_pad: 1.1
net_width: 24
antialias: true
train_steps: 6000
batch_size: 32
lr: 0.003
sigma_cells: 1.0
train_threads: 2
train_time_limit_s: 4000.0
score_ladder: [0, 0.1, 0.2, 0.4]
reproj_ladder_px: [2, 3, 4, 6]
heatmap_peaks: 3
noise_ladder_px: [0, 0.5, 1, 2, 4]
iso_v_h_mps: 1.6
iso_v_r_mps: 0.5
iso_t_r_s: 0.1
iso_t_s_s: 0.3
iso_stop_m: 0.1
iso_intrusion_m: 0.0
iso_z_r_m: 0.01
z_d_quantile: 0.99
z_d_near_m: 1.5
monitor_limb_radius_m: 0.07
monitor_torso_radius_m: 0.15
monitor_head_radius_m: 0.12
n_approaches: 100
approach_fps: 10.0
approach_start_m: 2.2
approach_speed_mps: 1.2
approach_hold_frames: 3
approach_band_m: 0.15
timing_frames: 40
