# Notebook 06, default profile (make solvepnp). Keys and ranges: src/kpwork/assets/params_schema.yaml
seed: 0
# Logitech C920 at 960x720 (4:3): a typical calibration, not seed 004's (it reports none)
image_width_px: 960
image_height_px: 720
fx_px: 935.0
fy_px: 933.0
cx_px: 482.0
cy_px: 357.5
k1: 0.08
k2: -0.2
p1: 0.001
p2: -0.0005
k3: 0.0
# seed 004 Fig. 1: board about 20 x 15 cm, logos about 9 x 3 cm, the upper-right one raised
board_w_m: 0.2
board_h_m: 0.15
logo_w_m: 0.09
logo_h_m: 0.03
board_top_m: 0.47
raised_logo: 1
raise_m: 0.02
# camera just below the board's top edge: seed 004's ground-truth y offsets were small
cam_height_m: 0.45
cam_pitch_deg: 0.0
# the six locations of seed 004 Fig. 2 (their coordinates are not given; left is -x)
loc_lateral_m: [0.0, 0.05, -0.2, -0.45, 0.2, 0.45]
loc_range_m: [0.5, 1.5, 0.7, 1.3, 0.7, 1.3]
loc_yaw_offset_deg: [0, 0, 0, 0, 0, 0]
images_per_location: 15
jitter_m: 0.002
jitter_deg: 0.2
detector_noise_px: 2.0
draws_per_image: 4
raise_ladder_m: [0, 0.002, 0.005, 0.01, 0.02, 0.05]
study_draws: 100
distance_ladder_m: [0.5, 0.75, 1.0, 1.5, 2.0]
noise_ladder_px: [1, 2, 4]
scale_ladder: [0.5, 1, 2]
autofocus_focal_rel: 0.03
recal_focal_rel: 0.01
recal_k1_delta: 0.05
pp_offset_px: 10.0
colmap_max_error_px: 12.0
mc_trials: 1000
mc_noise_min_px: 1.0
mc_noise_max_px: 4.0
mc_range_min_m: 0.4
mc_range_max_m: 1.6
mc_lateral_frac: 0.4
mc_yaw_jitter_deg: 5.0
crlb_trials: 500
rec_target: raised
rec_points: corners
# seed 004's whole Fig. 2 pattern: location draws within what §4 allows, each cause as a switch
fig2_sweep_draws: 60
fig2_sweep_images: 3
fig2_input_px: 512
# a Robotino is about 0.37-0.45 m across: a camera at its front edge, the base link at its centre
fig2_base_offset_m: 0.18
fig2_heading_max_deg: 10.0
fig2_min_rate: 0.5
