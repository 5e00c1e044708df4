seed: 0
dataset_root: data/synthetic/default
inpainted_root: data/inpainted/default
model_dir: data/models/default
conditions: "markers, telea, learned, clean"
excavator_conditions: "learned"
max_train_images: 2000
max_val_images: 60
coarse_scale: 0.25
coarse_width: 24
refine_width: 16
crop_px: 48
coarse_steps: 700
refine_steps: 700
batch_coarse: 16
batch_refine: 48
lr: 0.003
coord_weight: 0.2
time_budget_s: 600.0
oks_sigmas: "0.025, 0.025, 0.025, 0.025"
distractors: 0
refine_mode: plain
refine_head: regress
refine_scale: 0.5
hole_rho_px: "16, 6, 2"
infer_frames: 200
n_show: 8
