seed: 0
dataset_root: data/synthetic/smoke
inpainted_root: data/inpainted/smoke
model_dir: data/models/smoke
conditions: [markers, telea, learned, paired_exemplar, clean]  # paired_exemplar: an upper bound no real rig has
excavator_conditions: [learned]
headline_conditions: [learned, clean, paired_exemplar]  # trained alike, headline_seeds times each
headline_seeds: 2  # exercises the seeds and their spread in seconds
missing_data: fail  # as the default: the smoke runs of 02 and 03 make every condition and test_plain
max_train_images: 6
max_val_images: 2
coarse_scale: 0.25
coarse_width: 24
refine_width: 16
crop_px: 128
coarse_steps: 4
refine_steps: 4
refine_robots: [excavator]  # as the default profile
batch_coarse: 2
batch_refine: 4
lr: 0.003
coord_weight: 0.2
train_threads: 1  # per training; two one-thread trainings side by side did 1.5x the steps/s of one on two threads
train_workers: 2  # trainings at once, each in its own process (the checkpoints do not depend on it)
time_limit_s: 300.0
verdict_conditions: [markers, telea]
verdict_step_frac: 0.5
oks_sigmas: [0.025, 0.025, 0.025, 0.025]
distractors: 0
fill_jitter: 1.0  # as the default profile
fill_blur_px: 0.3
fill_sharpen: 4.0
coarse_coord_weight: 0.2
refine_mode: hole
refine_head: regress
refine_scale: 0.25
hole_rho_px: [8, 2]
wide_crop_px: 256
wide_scale: 0.125
wide_rho_px: [32, 8]
wide_steps: 3
passes: coarse_only  # as the default profile
reuse_models: false
infer_frames: 3
n_show: 2
