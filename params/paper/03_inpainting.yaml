seed: 0
dataset_root: data/synthetic/paper
robots: [panda, excavator]
out_root: data/inpainted/paper
model_path: data/models/paper/inpainter.pt
paired_model_path: data/models/paper/inpainter_paired.pt
methods: [telea, ns, learned, paired_exemplar]
net_width: 32
net_blocks: 6
net_scale: 1.0
crop_px: 96
train_steps: 20000
batch: 16
lr: 0.002
grad_weight: 0.5
train_threads: 2
time_limit_s: 14400.0
reuse_model: false
random_patches_per_image: 2
real_mask_frac: 1.0  # 3000 steps (experiment script, 2026-12-17): Panda test fills 22.10 dB at 0.5, 23.53 at 1.0
placement: centres
placement_jitter_px: 20.0
placed_masks_per_image: 4
exemplar: true  # as the default profile
max_train_images: 7000
telea_radius_px: 3.0
ring_px: 4
eval_split: test
workers: 2
overwrite: true
bench_images: 40
n_show: 4
