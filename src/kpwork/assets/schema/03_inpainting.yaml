# Parameters of notebook 03_inpainting (types and rules: README.md beside this file).
seed: {type: int, min: 0, config: inpaint.training.TrainConfig.seed, doc: "seed of patches, masks, initialisation and batches"}
dataset_root: {type: path, doc: "stage-02 output: <dataset_root>/<robot>/"}
robots: {type: str_list, choices: [panda, excavator], doc: "datasets to inpaint"}
out_root: {type: path, doc: "inpainted datasets go to <out_root>/<robot>/<method>/"}
model_path: {type: path, doc: "checkpoint of the learned inpainter (trained on the unpaired split alone)"}
paired_model_path: {type: path, doc: "checkpoint of the paired_exemplar inpainter (the upper bound trained on the paired clean renders)"}
methods: {type: str_list, choices: [telea, ns, learned, paired_exemplar], doc: "inpainting methods to run and compare; paired_exemplar is the upper bound that needs paired clean photos at labelled poses, which no real rig has"}
net_width: {type: int, min: 4, max: 128, config: inpaint.net.NetConfig.width, doc: "channels at full resolution (x2, x4 deeper)"}
net_blocks: {type: int, min: 1, max: 18, config: inpaint.net.NetConfig.blocks, doc: "FFC residual blocks at 1/4 resolution"}
net_scale: {type: float, choices: [1.0, 0.5, 0.25], config: inpaint.net.NetConfig.scale, doc: "resolution the net fills at, as a fraction of the image's (windows area-downscaled, the fill upscaled back)"}
crop_px: {type: int, min: 32, max: 512, config: inpaint.net.NetConfig.crop_px, doc: "training crop side; inference crops are at least this"}
train_steps: {type: int, min: 1, config: inpaint.training.TrainConfig.steps, doc: "optimiser steps (fewer if the time budget runs out)"}
batch: {type: int, min: 1, max: 512, config: inpaint.training.TrainConfig.batch, doc: "crops per step"}
lr: {type: float, min: 0.000001, max: 1.0, config: inpaint.training.TrainConfig.lr, doc: "peak learning rate (one-cycle schedule)"}
grad_weight: {type: float, min: 0.0, max: 10.0, config: inpaint.training.TrainConfig.grad_weight, doc: "weight of the image-gradient L1 term"}
train_threads: {type: int, min: 1, max: 256, config: inpaint.training.TrainConfig.threads, doc: "torch threads while training (part of what the figures depend on: float sums' order)"}
time_limit_s: {type: float, min: 1.0, doc: "a training still running after this many seconds stops the stage with an error and saves nothing (a guard; it never shortens a training)"}
reuse_model: {type: bool, doc: "load the checkpoint at model_path instead of training when it was trained with these params on as many patches (an error names what differs)"}
random_patches_per_image: {type: int, min: 0, max: 20, doc: "training patches at random robot pixels, besides one per marker"}
real_mask_frac: {type: float, min: 0.0, max: 1.0, config: inpaint.training.TrainConfig.real_mask_frac, doc: "share of training samples masked by their patch's marker-shaped mask (paired_exemplar: its configuration's real mask; learned: the one placed on the unpaired image); the rest random masks"}
placement: {type: str, choices: [centres, foreground, uniform], doc: "where the learned inpainter's training masks go on the unpaired images: about the labelled training markers' centres, on pixels unlike the image border, or anywhere (kpwork.inpaint.placement)"}
placement_jitter_px: {type: float, min: 0.0, max: 200.0, doc: "standard deviation of a placed mask's offset from its drawn marker centre"}
placed_masks_per_image: {type: int, min: 1, max: 32, doc: "training patches per unpaired image, each about its own placed mask"}
exemplar: {type: bool, doc: "paired_exemplar's net reads, beside the mask, an exemplar fill from the training split's clean renders (kpwork.exemplar; a training image's own render excluded) and learns to correct it"}
max_train_images: {type: int, min: 1, doc: "training images read per robot: clean training renders for paired_exemplar, unpaired images (and labelled masks) for learned"}
telea_radius_px: {type: float, min: 1.0, max: 30.0, doc: "neighbourhood radius of cv2.inpaint"}
ring_px: {type: int, min: 1, max: 32, doc: "width of the ring outside the mask where seams are scored"}
eval_split: {type: str, choices: [train, val, test, eval, trajectory], doc: "split the methods are scored on"}
workers: {type: int, min: 1, max: 64, doc: "processes that inpaint the datasets"}
overwrite: {type: bool, doc: "replace inpainted datasets made from other inputs (e.g. a retrained model)"}
bench_images: {type: int, min: 1, doc: "640x480 images timed for inpaint_images_per_s"}
n_show: {type: int, min: 1, max: 32, doc: "images in the comparison grid"}
