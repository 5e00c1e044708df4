# Parameters of notebook 09_keypoint_discovery (types and rules: README.md beside this file).
seed: {type: int, min: 0, doc: "seed of every random draw and training in the stage"}
image_px: {type: int, min: 32, max: 512, multiple_of: 16, doc: "side of the square captured image (renders, composites, baseline)"}
fov_deg: {type: float, min: 5.0, max: 120.0, doc: "horizontal field of view of the camera"}
diameter_m: {type: float, min: 0.01, max: 2.0, doc: "every object scaled to this bounding-box diagonal (seed 003: shoes, about 0.3 m)"}
camera_radius_m: {type: float, min: 0.05, max: 5.0, doc: "cameras on a sphere of this radius about the object's centre"}
elevation_min_deg: {type: float, min: -80.0, max: 85.0, le: elevation_max_deg, doc: "lowest camera elevation"}
elevation_max_deg: {type: float, min: -80.0, max: 85.0, doc: "highest camera elevation"}
max_dazimuth_deg: {type: float, min: 0.0, max: 180.0, doc: "a pair's second camera within this azimuth of the first"}
seg_classes: {type: str_list, doc: "objects of the copy-paste set (pybullet_data names, random_NNN for random_urdfs)"}
views_per_class: {type: int, min: 1, max: 10000, doc: "single-object views per class for the training composites"}
test_views_per_class: {type: int, min: 1, max: 10000, doc: "held-out single-object views per class for the test composites"}
val_views_per_class: {type: int, min: 1, max: 10000, doc: "single-object views per class for the validation composites (apart from both others)"}
cp_train_images: {type: int, min: 1, max: 100000, doc: "copy-paste training images (seed 003: 10000)"}
cp_test_images: {type: int, min: 1, max: 100000, doc: "held-out copy-paste test images, read once by the final evaluation (seed 003: 2000 validation)"}
cp_val_images: {type: int, min: 1, max: 100000, doc: "copy-paste validation images: the segmenter's decoding is chosen on them"}
cp_max_instances: {type: int, min: 1, max: 20, doc: "1 to this many objects per composite (seed 003: 7)"}
cp_scale_min: {type: float, min: 0.05, max: 2.0, le: cp_scale_max, doc: "smallest paste scale"}
cp_scale_max: {type: float, min: 0.05, max: 2.0, doc: "largest paste scale"}
cp_min_area_px: {type: int, min: 1, max: 10000, doc: "instances with fewer visible pixels are dropped (truth) or not reported (predictions)"}
seg_widths: {type: int_list, min: 4, max: 512, doc: "channels of the segmenter's U-Net levels"}
seg_steps: {type: int, min: 1, max: 1000000, doc: "segmenter training steps"}
seg_batch: {type: int, min: 1, max: 256, doc: "segmenter batch size"}
seg_lr: {type: float, min: 1.0e-6, max: 1.0, doc: "segmenter peak learning rate (one-cycle)"}
seg_heat_weight: {type: float, min: 0.0, max: 10000.0, doc: "weight of the centre heat-map loss (0: the head is left untrained; the decoding reads the offsets' votes)"}
seg_sigma_px: {type: float, min: 0.5, max: 50.0, doc: "width of each centre's Gaussian"}
seg_vote_threshs: {type: float_list, min: 0.0, max: 10000.0, doc: "candidate vote counts a centre must exceed (smoothed votes); the one with the best validation segm AP is used"}
seg_scores: {type: str_list, doc: "candidate instance scores for COCO's ranking (votes, class, heat: kpwork.segmenter.group); chosen on validation with the threshold"}
seg_nms_px: {type: int, min: 1, max: 99, doc: "window of the vote-map peak search (odd)"}
kp_classes: {type: str_list, doc: "object classes whose keypoints are discovered (among seg_classes)"}
kp_train_pairs: {type: int, min: 1, max: 100000, doc: "training pairs per keypoint class (seed 003: 3000 in all)"}
kp_val_pairs: {type: int, min: 1, max: 100000, doc: "validation pairs per class (the ablation tables)"}
kp_test_pairs: {type: int, min: 1, max: 100000, doc: "held-out test pairs per class (the final figures, read once)"}
kp_input_px: {type: int, min: 16, max: 512, multiple_of: 4, doc: "side of the keypoint net's masked input"}
kp_crop_margin: {type: float, min: 0.0, max: 2.0, doc: "the net reads a square crop about the object's mask, grown by this share of its side on each side"}
n_kp: {type: int, min: 3, max: 64, doc: "keypoints per class (seed 003: 10)"}
kp_width: {type: int, min: 4, max: 512, config: keypointnet.TrainConfig.width, doc: "channels of the keypoint net"}
kp_steps: {type: int, min: 1, max: 1000000, config: keypointnet.TrainConfig.steps, doc: "steps of every keypoint training (seed 003: 200K; Table 4 at 5K)"}
kp_seeds: {type: int, min: 1, max: 20, doc: "seeds of Table 8's run: the spread each ablation is set beside"}
kp_batch: {type: int, min: 1, max: 256, config: keypointnet.TrainConfig.batch, doc: "pairs per keypoint training batch"}
kp_lr: {type: float, min: 1.0e-6, max: 1.0, config: keypointnet.TrainConfig.lr, doc: "keypoint net peak learning rate (one-cycle; seed 003 Table 8: 1e-2, Table 6's best row: 1e-3)"}
loss_pose: {type: float, min: 0.0, config: keypointnet.LossConfig.pose, doc: "pose loss weight (Table 8: 1.0)"}
loss_con: {type: float, min: 0.0, config: keypointnet.LossConfig.con, doc: "multi-view consistency weight (Table 8: 10.0)"}
loss_sep: {type: float, min: 0.0, config: keypointnet.LossConfig.sep, doc: "separation weight (Table 8: 100.0)"}
loss_sill: {type: float, min: 0.0, config: keypointnet.LossConfig.sill, doc: "silhouette weight (Table 8: 2.0)"}
loss_variance: {type: float, min: 0.0, config: keypointnet.LossConfig.variance, doc: "variance weight (Table 8: 0.5)"}
loss_depth: {type: float, min: 0.0, config: keypointnet.LossConfig.depth, doc: "SparKey depth loss weight (Table 8: 1.0)"}
sep_delta: {type: float, min: 0.0, config: keypointnet.LossConfig.sep_delta, doc: "separation threshold, m^2 (Table 8: 0.001)"}
pose_noise: {type: float, min: 0.0, config: keypointnet.LossConfig.noise, doc: "noise on the points before Procrustes, m (Table 8: 0.01)"}
pose_noise_small: {type: float, min: 0.0, doc: "the Table 6 ablation's smaller noise, m (seed 003: 0.001)"}
occlusion_rate: {type: float, min: 0.0, max: 1.0, doc: "share of views occluded by a quarter in the augmentation run (seed 003: 0.25)"}
distinct_tol_m: {type: float, min: 0.0, max: 1.0, doc: "keypoints closer than this in 3D count as one"}
orb_patch_px: {type: int, min: 5, max: 63, config: kp_baseline.BaselineConfig.patch_px, doc: "ORB patch size and edge margin of the baseline"}
ransac_max_error_m: {type: float, min: 1.0e-5, max: 1.0, config: kp_baseline.BaselineConfig.ransac_max_error_m, doc: "baseline's RANSAC inlier distance"}
train_threads: {type: int, min: 1, max: 64, config: keypointnet.TrainConfig.threads, doc: "torch threads of every training (part of the result)"}
train_workers: {type: int, min: 1, max: 64, doc: "trainings run at once, one process each (not part of the result)"}
