seed: 0
dataset_root: data/synthetic/paper
inpainted_root: data/inpainted/paper
model_dir: data/models/paper
conditions: [markers, telea, learned, paired_exemplar, clean]  # paired_exemplar: an upper bound no real rig has
excavator_conditions: [markers, telea, learned, paired_exemplar, clean]
headline_conditions: [learned, clean, paired_exemplar]  # trained alike, headline_seeds times each
headline_seeds: 3
missing_data: fail
max_train_images: 5000
max_val_images: 60
coarse_scale: 0.25
coarse_width: 32
refine_width: 24
crop_px: 256
coarse_steps: 6000
refine_steps: 6000
refine_robots: [panda, excavator]  # passes checkpoint and notebook 07 no_wide read the Panda detectors' context stages
batch_coarse: 16
batch_refine: 32
lr: 0.003
coord_weight: 0.2
train_threads: 1  # per training; two one-thread trainings side by side did 1.5x the steps/s of one on two threads
train_workers: 2  # trainings at once, each in its own process (the checkpoints do not depend on it)
time_limit_s: 14400.0
verdict_conditions: [markers, telea]
verdict_step_frac: 1.0  # the paper profile trains every condition alike
oks_sigmas: [0.025, 0.025, 0.025, 0.025]
distractors: 0
fill_jitter: 1.0  # every sample; with fill_blur_px 0.3, half are sharpened by up to fill_sharpen, half left about as they are
fill_blur_px: 0.3
fill_sharpen: 4.0
coarse_coord_weight: 0.2
refine_mode: hole
refine_head: regress
refine_scale: 0.5
hole_rho_px: [8, 4, 2]
wide_crop_px: 0
wide_scale: 0.25
wide_rho_px: [32, 16, 8]
wide_steps: 6000
passes: checkpoint  # the longer-trained context passes of this profile are not measured against the coarse net yet
reuse_models: false
infer_frames: 200
n_show: 8
