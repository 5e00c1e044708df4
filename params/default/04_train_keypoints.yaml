seed: 0
dataset_root: data/synthetic/default
inpainted_root: data/inpainted/default
model_dir: data/models/default
conditions: [markers, telea, learned, paired_exemplar, clean]  # paired_exemplar: an upper bound no real rig has
excavator_conditions: [learned]
headline_conditions: [learned, clean, paired_exemplar]  # trained alike, headline_seeds times each
headline_seeds: 1  # 3 seeds do not fit the default hour (docs/findings/fair-protocol.md); the paper profile trains 3
missing_data: fail
max_train_images: 2000
max_val_images: 60
coarse_scale: 0.25
coarse_width: 24
refine_width: 16
crop_px: 256
coarse_steps: 1200  # experiments/steps_sweep.py (validation): 600/1200/2500 steps 0.79/0.66/0.51 px; docs/findings/training-time.md
refine_steps: 300  # the refine net of refine_robots: notebook 05 reads the excavator detector with it
refine_robots: [excavator]  # notebook 05 reads the excavator detector with its refine pass (detector_passes no_wide); the Panda detectors are read coarse_only
batch_coarse: 16
batch_refine: 32
lr: 0.003
coord_weight: 0.2
train_threads: 1  # per training; two one-thread trainings side by side did 1.5x the steps/s of one on two threads
train_workers: 2  # trainings at once, each in its own process (the checkpoints do not depend on it)
time_limit_s: 1800.0  # a guard per condition: about 3x its training's time on a 2-core laptop
verdict_conditions: [markers, telea]
verdict_step_frac: 0.5  # their errors (15-20 px) are tens of times the others'; with 2 train_workers they cost no wall time
oks_sigmas: [0.025, 0.025, 0.025, 0.025]
distractors: 0
fill_jitter: 1.0  # every sample; with fill_blur_px 0.3, half are sharpened by up to fill_sharpen, half left about as they are
fill_blur_px: 0.3
fill_sharpen: 4.0
coarse_coord_weight: 0.2  # 2000 steps (experiment script, 2026-12-17): learned 1.00 -> 0.78 px, clean 0.77 -> 0.52 px
refine_mode: hole
refine_head: regress
refine_scale: 0.375
hole_rho_px: [8, 2]
wide_crop_px: 0
wide_scale: 0.25
wide_rho_px: [32, 8]
wide_steps: 600
passes: coarse_only  # notebook 04 at c6e8dfe: the context passes cost learned 0.17 px and clean 0.24 px (0.871, 0.642 against 0.702, 0.400) at 4x the time
reuse_models: false
infer_frames: 200
n_show: 8
