# Parameters of notebook 06_solvepnp_failure (types and rules: README.md beside this file).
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
