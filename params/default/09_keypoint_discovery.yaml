# Notebook 09, default profile (a 2-core CPU, <= 15 min). Keys and ranges: src/kpwork/assets/schema/09_keypoint_discovery.yaml
# loss weights: seed 003 Table 8; 96 px captures, 64 px keypoint input (docs/findings/keypoint-discovery.md)
seed: 0
image_px: 96
fov_deg: 30.0
diameter_m: 0.25
camera_radius_m: 0.6
elevation_min_deg: 10.0
elevation_max_deg: 60.0
max_dazimuth_deg: 60.0
seg_classes: [duck, teddy, lego, soccerball, bunny, random_000]
views_per_class: 60
test_views_per_class: 20
val_views_per_class: 20
cp_train_images: 600
cp_test_images: 150
cp_val_images: 150
cp_max_instances: 7
cp_scale_min: 0.35
cp_scale_max: 0.8
cp_min_area_px: 20
seg_widths: [12, 24, 48, 96]
seg_steps: 5000
seg_batch: 6
seg_lr: 0.01
seg_heat_weight: 0.0
seg_sigma_px: 3.0
seg_vote_threshs: [3, 10, 20, 40]
seg_scores: [votes, class]
seg_nms_px: 7
kp_classes: [duck, teddy, bunny]
kp_train_pairs: 150
kp_val_pairs: 30
kp_test_pairs: 40
kp_input_px: 64
kp_crop_margin: 0.1
n_kp: 10
kp_width: 32
kp_steps: 2400
kp_seeds: 3
kp_batch: 4
kp_lr: 0.003
loss_pose: 1.0
loss_con: 10.0
loss_sep: 100.0
loss_sill: 2.0
loss_variance: 0.5
loss_depth: 1.0
sep_delta: 0.001
pose_noise: 0.01
pose_noise_small: 0.001
occlusion_rate: 0.25
distinct_tol_m: 0.01
orb_patch_px: 15
ransac_max_error_m: 0.01
train_threads: 1
train_workers: 2
