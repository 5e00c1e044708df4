seed: 0
camera_dir: data/calibration/default
out_root: data/synthetic/default
robots: [panda, excavator]
workers: 2
overwrite: false
panda_n_train: 1600  # with 1200 detector steps of 16 images each image is seen 12 times; an hour for make reproduce (docs/findings/training-time.md)
panda_n_val: 200
panda_n_test: 200
panda_n_eval: 20
panda_n_trajectory: 150
panda_n_unpaired: 800
excavator_n_train: 1000
excavator_n_val: 100
excavator_n_test: 100
excavator_n_eval: 20
excavator_n_trajectory: 150
excavator_n_unpaired: 500
trajectory_waypoints: 6
unpaired_min_dist_rad: 0.05
label_supersample: 3
mask_scale: 1.5
mask_grow_px: 3
bb_size_px: 40.0
image_noise_std: 2.0
randomize_light: true
randomize_background: false
background_rgb: [96, 104, 112]
clutter: true
blur_sigma_px: 0.6
min_side_px: 15.0
max_normal_deg: 60.0
n_show: 6
bench_pairs: 240
