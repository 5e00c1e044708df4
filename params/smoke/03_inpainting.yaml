seed: 0
dataset_root: data/synthetic/smoke
robots: [panda, excavator]
out_root: data/inpainted/smoke
model_path: data/models/smoke/inpainter.pt
paired_model_path: data/models/smoke/inpainter_paired.pt
methods: [telea, ns, learned, paired_exemplar]
net_width: 16
net_blocks: 4
net_scale: 1.0
crop_px: 64
train_steps: 8
batch: 4
lr: 0.002
grad_weight: 0.5
train_threads: 2
time_limit_s: 300.0
reuse_model: false
random_patches_per_image: 2
real_mask_frac: 1.0  # as the default profile
placement: centres
placement_jitter_px: 20.0
placed_masks_per_image: 2
exemplar: true  # as the default profile
max_train_images: 6
telea_radius_px: 3.0
ring_px: 4
eval_split: test
workers: 1
overwrite: true
bench_images: 2
n_show: 2
