seed: 0
camera_dir: data/calibration/smoke
out_root: data/synthetic/smoke
robots: "panda, excavator"
workers: 1
overwrite: false
panda_n_train: 6
panda_n_val: 2
panda_n_test: 3
panda_n_eval: 4
panda_n_trajectory: 5
excavator_n_train: 4
excavator_n_val: 2
excavator_n_test: 3
excavator_n_eval: 2
excavator_n_trajectory: 4
trajectory_waypoints: 6
label_supersample: 3
mask_scale: 1.5
bb_size_px: 40.0
image_noise_std: 0.0
randomize_light: true
randomize_background: false
background_rgb: "96, 104, 112"
min_side_px: 15.0
max_normal_deg: 60.0
n_show: 4
bench_pairs: 6
