# Parameters of notebook 04_train_keypoints (types and rules: README.md beside this file).
seed: {type: int, min: 0, config: detector.training.TrainConfig.seed, doc: "seed of initialisation, batches and augmentation"}
dataset_root: {type: path, doc: "stage-02 output: <dataset_root>/<robot>/"}
inpainted_root: {type: path, doc: "stage-03 output: <inpainted_root>/<robot>/<method>/"}
model_dir: {type: path, doc: "checkpoints detector_<robot>_<condition>.pt (seed index 0) and detector_<robot>_<condition>_seed<k>.pt go here"}
conditions: {type: str_list, choices: [markers, telea, ns, learned, paired_exemplar, clean], doc: "Panda training conditions (same network each; paired_exemplar: an upper bound needing paired clean photos no real rig has)"}
excavator_conditions: {type: str_list, choices: [markers, telea, ns, learned, paired_exemplar, clean], doc: "excavator training conditions"}
headline_conditions: {type: str_list, choices: [markers, telea, ns, learned, paired_exemplar, clean], doc: "Panda conditions trained alike (same steps, schedule, images) headline_seeds times and reported as mean and std over seeds; none may be a verdict condition"}
headline_seeds: {type: int, min: 1, max: 10, doc: "trainings (seeds seed, seed+1, ...) of each headline condition"}
missing_data: {type: str, choices: [fail, skip], doc: "a condition whose images or a test_plain split the data lacks: fail (an error naming the stage that makes it) or skip (left out, with a note)"}
max_train_images: {type: int, min: 1, doc: "training images read per condition"}
max_val_images: {type: int, min: 1, doc: "validation images scored during training"}
coarse_scale: {type: float, min: 0.1, max: 1.0, doc: "input scale of the coarse stage"}
coarse_width: {type: int, min: 4, max: 128, doc: "channels of the coarse net's first stage"}
refine_width: {type: int, min: 4, max: 128, doc: "channels of the refinement net's first stage"}
crop_px: {type: int, min: 16, max: 512, multiple_of: 8, scaled_multiple_of: {by: refine_scale, of: 32, when: {refine_mode: hole}}, doc: "side of the full-resolution refinement crops (multiple of 8; in hole mode times refine_scale a multiple of 32)"}
coarse_steps: {type: int, min: 1, config: detector.training.TrainConfig.coarse_steps, doc: "optimiser steps of the coarse stage"}
refine_steps: {type: int, min: 1, config: detector.training.TrainConfig.refine_steps, doc: "optimiser steps of the refinement stage (detectors of refine_robots only)"}
refine_robots: {type: str_list, choices: [panda, excavator], empty: true, doc: "robots whose detectors train the context stages (refine, wide; empty: none); the others train the coarse net alone and are read with passes coarse_only only"}
batch_coarse: {type: int, min: 1, max: 512, config: detector.training.TrainConfig.batch_coarse, doc: "images per coarse step"}
batch_refine: {type: int, min: 1, max: 2048, config: detector.training.TrainConfig.batch_refine, doc: "crops per refinement step"}
lr: {type: float, min: 0.000001, max: 1.0, config: detector.training.TrainConfig.lr, doc: "peak learning rate (one-cycle)"}
coord_weight: {type: float, min: 0.0, max: 100.0, config: detector.training.TrainConfig.coord_weight, doc: "weight of the soft-argmax coordinate L1 (px)"}
train_threads: {type: int, min: 1, max: 256, config: detector.training.TrainConfig.threads, doc: "torch threads while training (part of what the figures depend on: float sums' order)"}
train_workers: {type: int, min: 1, max: 64, doc: "trainings run at once, each in its own process on train_threads threads (the checkpoints do not depend on it)"}
time_limit_s: {type: float, min: 1.0, doc: "a condition's training still running after this many seconds stops the stage with an error and saves nothing (a guard; it never shortens a training)"}
verdict_conditions: {type: str_list, choices: [markers, telea, ns, learned, paired_exemplar, clean], doc: "conditions that only show a failure (markers, telea): trained for verdict_step_frac of the steps"}
verdict_step_frac: {type: float, min: 0.01, max: 1.0, doc: "share of every stage's steps the verdict_conditions train"}
oks_sigmas: {type: float_list, min: 0.0001, max: 1.0, doc: "per-keypoint COCO OKS sigmas (seed 002 edited them for its keypoints)"}
distractors: {type: int, min: 0, max: 20, config: detector.training.TrainConfig.distractors, doc: "inpainted marker-sized blobs added away from the keypoints per training sample (0: none)"}
fill_jitter: {type: float, min: 0.0, max: 1.0, config: detector.training.TrainConfig.fill_jitter, doc: "chance per coarse training sample that the pixels under its inpainting mask are blurred or sharpened by a random amount (every condition; 0: never)"}
fill_blur_px: {type: float, min: 0.05, max: 5.0, config: detector.training.TrainConfig.fill_blur_px, doc: "fill jitter's largest blur sigma, in coarse-input pixels"}
fill_sharpen: {type: float, min: 0.0, max: 20.0, config: detector.training.TrainConfig.fill_sharpen, doc: "fill jitter's largest unsharp-masking amount (detail of a sigma-1 blur, added)"}
coarse_coord_weight: {type: float, min: 0.0, max: 100.0, config: detector.training.TrainConfig.coarse_coord_weight, doc: "weight of an L1 loss (output cells) on the coarse net's decoded sub-cell position beside its focal loss (0: the focal loss alone)"}
refine_mode: {type: str, choices: [plain, hole], doc: "plain: the refinement sees the whole crop; hole: a disc hiding every marker's footprint is blanked around each estimate (train and test)"}
refine_head: {type: str, choices: [heatmap, regress], doc: "hole mode: heatmap soft-argmax, or regression of the offset from the crop centre"}
refine_scale: {type: float, min: 0.1, max: 1.0, doc: "hole mode: the refinement crop is resized by this"}
hole_rho_px: {type: float_list, min: 0.5, max: 64.0, doc: "hole mode: estimate error assumed by each refinement pass (training draws it log-uniformly in their range)"}
wide_crop_px: {type: int, min: 0, max: 640, scaled_multiple_of: {by: wide_scale, of: 32, when: {refine_mode: hole}}, doc: "hole mode: side of the wide stage's crops (0: no wide stage between coarse and refinement)"}
wide_scale: {type: float, min: 0.05, max: 1.0, doc: "hole mode: the wide crops are resized by this (times wide_crop_px a multiple of 32)"}
wide_rho_px: {type: float_list, min: 0.5, max: 128.0, doc: "hole mode: estimate error assumed by each wide pass"}
wide_steps: {type: int, min: 1, config: detector.training.TrainConfig.wide_steps, doc: "optimiser steps of the wide stage"}
passes: {type: str, choices: [checkpoint, no_wide, coarse_only], doc: "pass schedule every evaluation and the speed figure use (kpwork.detector.apply_passes); the pass ablation measures the others"}
reuse_models: {type: bool, doc: "load each checkpoint that exists instead of training, when it was trained with these params on exactly these images (else an error names what differs); a condition without one is trained"}
infer_frames: {type: int, min: 1, doc: "frames timed for infer_ms_per_frame (batch 1, 640x480)"}
n_show: {type: int, min: 1, max: 40, doc: "images in the prediction grids"}
