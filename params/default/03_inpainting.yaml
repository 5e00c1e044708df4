seed: 0
dataset_root: data/synthetic/default
robots: [panda, excavator]
out_root: data/inpainted/default
model_path: data/models/default/inpainter.pt
paired_model_path: data/models/default/inpainter_paired.pt
methods: [telea, ns, learned, paired_exemplar]
net_width: 16
net_blocks: 4
net_scale: 0.25  # the detector reads a quarter-size image: fill what it sees (README, 2026-12-17: 0.747 px against 0.916 at 1/2)
crop_px: 160  # 40 net pixels, as 80 were at 1/2: twice the context at the same cost per step
train_steps: 1500  # docs/findings/training-time.md: the validation curve of a 3000-step run, and an hour for make reproduce
batch: 16
lr: 0.002
grad_weight: 0.5
train_threads: 2
time_limit_s: 1800.0  # a guard: about 3x the training's time on a 2-core laptop
reuse_model: false
random_patches_per_image: 2
real_mask_frac: 1.0  # 3000 steps (experiment script, 2026-12-17): Panda test fills 22.10 dB at 0.5, 23.53 at 1.0
placement: centres
placement_jitter_px: 20.0
placed_masks_per_image: 4
exemplar: true
max_train_images: 3000
telea_radius_px: 3.0
ring_px: 4
eval_split: test
workers: 2
overwrite: true
bench_images: 40
n_show: 4
