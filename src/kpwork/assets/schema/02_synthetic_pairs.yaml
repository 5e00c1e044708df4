# Parameters of notebook 02_synthetic_pairs (types and rules: README.md beside this file).
seed: {type: int, min: 0, config: datasets.config.GenConfig.seed, doc: "seed of every random draw (configurations, lights, noise)"}
camera_dir: {type: path, doc: "stage-01 output: camera_true.json renders, camera.json labels"}
out_root: {type: path, doc: "datasets are written to <out_root>/<robot>/"}
robots: {type: str_list, choices: [panda, excavator], doc: "datasets to generate"}
workers: {type: int, min: 1, max: 64, doc: "render processes (one pybullet client each)"}
overwrite: {type: bool, doc: "replace a dataset folder made with other params"}
panda_n_train: {type: int, min: 0, doc: "Panda training pairs"}
panda_n_val: {type: int, min: 0, doc: "Panda validation pairs"}
panda_n_test: {type: int, min: 0, doc: "Panda test pairs (random configurations)"}
panda_n_eval: {type: int, min: 0, doc: "seed 000's evaluation set: configurations spread over the workspace"}
panda_n_trajectory: {type: int, min: 0, doc: "frames of one continuous Panda motion"}
panda_n_unpaired: {type: int, min: 0, doc: "Panda marker-free images at configurations of no labelled split (no labels, no angles)"}
excavator_n_train: {type: int, min: 0, doc: "excavator training pairs"}
excavator_n_val: {type: int, min: 0, doc: "excavator validation pairs"}
excavator_n_test: {type: int, min: 0, doc: "excavator test pairs"}
excavator_n_eval: {type: int, min: 0, doc: "excavator spread-out evaluation configurations"}
excavator_n_trajectory: {type: int, min: 0, doc: "frames of one continuous excavator motion"}
excavator_n_unpaired: {type: int, min: 0, doc: "excavator marker-free images at configurations of no labelled split"}
trajectory_waypoints: {type: int, min: 2, max: 100, config: datasets.config.GenConfig.trajectory_waypoints, doc: "random waypoints of the continuous motion"}
unpaired_min_dist_rad: {type: float, min: 0.0, max: 3.0, config: datasets.config.GenConfig.unpaired_min_dist_rad, doc: "an unpaired configuration is redrawn when its largest joint difference to any labelled one is this or less"}
label_supersample: {type: int, choices: [1, 3, 5], config: datasets.config.GenConfig.label_supersample, doc: "re-detect each found marker on a window rendered at this factor"}
mask_scale: {type: float, min: 1.0, max: 4.0, config: datasets.config.GenConfig.mask_scale, doc: "inpainting mask = detected marker polygon scaled about its centre"}
mask_grow_px: {type: int, min: 0, max: 20, config: datasets.config.GenConfig.mask_grow_px, doc: "... then grown by this many pixels (covers the defocus spread and the small markers' quiet zone)"}
bb_size_px: {type: float, min: 1.0, max: 400.0, config: datasets.config.GenConfig.bb_size_px, doc: "side of the per-keypoint box in the seed-000 JSON"}
image_noise_std: {type: float, min: 0.0, max: 50.0, config: datasets.config.GenConfig.image_noise_std, doc: "Gaussian sensor noise, grey levels (same draw on both images of a pair)"}
randomize_light: {type: bool, config: datasets.config.GenConfig.randomize_light, doc: "random light direction, colour and coefficients per pair"}
randomize_background: {type: bool, config: datasets.config.GenConfig.randomize_background, doc: "random uniform background colour per pair (seed 000: one uniform background)"}
background_rgb: {type: int_list, min: 0, max: 255, length: 3, config: datasets.config.GenConfig.background_rgb, doc: "the uniform background colour"}
clutter: {type: bool, config: datasets.config.GenConfig.clutter, doc: "random procedural backdrop and floor and pybullet_data objects (never in front of the robot) per image; adds the test_plain split"}
blur_sigma_px: {type: float, min: 0.0, max: 5.0, config: datasets.config.GenConfig.blur_sigma_px, doc: "Gaussian defocus sigma (px), same on both images of a pair; none on test_plain"}
min_side_px: {type: float, min: 1.0, config: datasets.config.GenConfig.min_side_px, doc: "markers at least this big count towards marker_detect_rate"}
max_normal_deg: {type: float, min: 0.0, max: 90.0, config: datasets.config.GenConfig.max_normal_deg, doc: "... and whose normal is within this angle of the camera axis"}
n_show: {type: int, min: 1, max: 64, doc: "pairs shown in the grid"}
bench_pairs: {type: int, min: 1, max: 10000, doc: "pairs per robot of the timed benchmark (a throw-away dataset)"}
