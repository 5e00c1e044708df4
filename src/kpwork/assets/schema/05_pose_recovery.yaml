# Parameters of notebook 05_pose_recovery (types and rules: README.md beside this file).
seed: {type: int, min: 0, doc: "seed of every random draw in the stage"}
calibration_dir: {type: path, doc: "stage 01 output: camera.json (calibrated) and camera_true.json"}
fk_configs: {type: int, min: 1, max: 10000, doc: "random configurations for the FK-vs-pybullet check"}
jacobian_configs: {type: int, min: 1, max: 10000, doc: "random configurations for the finite-difference check"}
n_configs: {type: int, min: 2, max: 100000, doc: "in-view configurations per noise level"}
margin_px: {type: float, min: 0.0, max: 200.0, doc: "keypoints at least this far inside the image"}
noise_ladder_px: {type: float_list, min: 0.0, max: 50.0, contains: 1.0, doc: "pixel noise std levels (must hold 1.0)"}
compare_noise_px: {type: float, min: 0.0, max: 50.0, doc: "noise of the method comparison"}
init_perturb_deg: {type: float, min: 0.0, max: 90.0, doc: "std of the start's offset from the truth"}
oks_k_px: {type: float, min: 0.01, max: 1000.0, doc: "OKS scale k of seed 002 §4.3.3.2"}
huber_px: {type: float, min: 0.01, max: 1000.0, doc: "Huber loss scale"}
cold_fail_deg: {type: float, min: 0.1, max: 180.0, doc: "a cold-start solve failed if a joint is off by more"}
occlusion_configs: {type: int, min: 1, max: 100000, doc: "configurations per hidden keypoint"}
excavator_base_yaw_rad: {type: float, min: -3.1416, max: 3.1416, doc: "excavator base yaw in the world (robots.yaml: -0.45)"}
placement_yaws_rad: {type: float_list, min: -3.1416, max: 3.1416, doc: "base yaws of the placement study"}
placement_configs: {type: int, min: 1, max: 100000, doc: "configurations per yaw in the placement study"}
traj_frames: {type: int, min: 10, max: 100000, doc: "frames per trajectory"}
traj_fs_hz: {type: float, min: 0.1, max: 1000.0, doc: "frame rate (seed 002: 5 Hz)"}
traj_segment_s: {type: float, min: 0.1, max: 100.0, doc: "duration of one joint move"}
traj_hold_s: {type: float, min: 0.0, max: 100.0, doc: "rest after each move"}
traj_noise_px: {type: float, min: 0.0, max: 50.0, doc: "keypoint noise along trajectories"}
traj_latency_s: {type: float, min: 0.0, max: 10.0, doc: "seed 002 §5.5.1: each estimate arrives this late (the thesis: 1.33 s in the joint computation); the late rows of the trajectory table"}
filter_order: {type: int, min: 1, max: 8, doc: "Butterworth order (seed 002: 2)"}
filter_cutoff_hz: {type: float, min: 0.01, max: 500.0, doc: "Butterworth cut-off (seed 002: 0.7 Hz)"}
dataset_dir: {type: path, doc: "excavator dataset of stage 02 (its images' keypoints are used when it exists)"}
dataset_split: {type: str, doc: "split of dataset_dir to evaluate"}
detector_path: {type: path, doc: "trained keypoint detector of stage 04 (section skipped when absent)"}
detector_image_kind: {type: str, choices: [clean, markers, inpainted], doc: "which images the detector reads"}
detector_min_score: {type: float, min: 0.0, max: 1.0, doc: "keypoints scored below are invisible"}
detector_passes: {type: str, choices: [checkpoint, no_wide, coarse_only], doc: "hole-mode pass schedule: the checkpoint's, without the wide stage, or the coarse net alone (notebook 04's pass ablation)"}
max_images: {type: int, min: 1, max: 100000, doc: "at most this many dataset images"}
