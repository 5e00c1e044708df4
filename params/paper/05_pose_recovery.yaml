# Notebook 05, paper profile. Keys and ranges: src/kpwork/assets/params_schema.yaml
seed: 0
calibration_dir: data/calibration/paper
fk_configs: 1000
jacobian_configs: 200
n_configs: 600
margin_px: 10.0
noise_ladder_px: [0, 0.5, 1, 1.5, 2, 3, 4, 5]
compare_noise_px: 1.0
init_perturb_deg: 5.0
oks_k_px: 5.0
huber_px: 2.0
cold_fail_deg: 10.0
occlusion_configs: 200
# robots.yaml's pose; section b shows the Cramér–Rao bound for other yaws
excavator_base_yaw_rad: -0.45
placement_yaws_rad: [0.3, 0.0, -0.225, -0.45, -0.675, -0.9, -1.2]
placement_configs: 200
traj_frames: 1500
# seed 002: 5 Hz estimates, 2nd-order Butterworth at 0.7 Hz (eq. 5.2)
traj_fs_hz: 5.0
traj_segment_s: 3.0
traj_hold_s: 1.0
traj_noise_px: 1.0
traj_latency_s: 1.33  # seed 002 §5.5.1: latency of the joint computation, estimates at 5 Hz
filter_order: 2
filter_cutoff_hz: 0.7
dataset_dir: data/synthetic/paper/excavator
dataset_split: test
detector_path: data/models/paper/detector_excavator_learned.pt
detector_image_kind: clean
detector_min_score: 0.5
detector_passes: no_wide  # notebook 04: the wide stage added error (passes_* metrics)
max_images: 1000
