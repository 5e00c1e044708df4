# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 · Keypoint detectors trained on inpainted images, tested on a robot without markers
#
# Seed 000's claim: a detector trained on images whose markers were inpainted away finds the same
# points on a robot that never wore markers: 2.19 px mean error, 98.75 % within 5 px, 100 %
# within 10 px on 20 Panda configurations (Keypoint R-CNN, ImageNet-pretrained ResNet-50).
# Seed 002 reports keypoint AP 0.987 on its excavator. Here the same network and the same
# budget are trained under each **condition** and tested on the same clean (never-marked) test
# renders against the *exact* projections of the 3D marker centres:
#
# * `markers`: the raw marker images (the detector may learn to find markers, not robot parts);
# * `telea`: OpenCV-inpainted;
# * `learned`: inpainted by stage 03's **fair** inpainter, trained only on the marker-free
#   `unpaired` renders (configurations disjoint from every labelled split), as seed 000 fine-tunes
#   LaMa on a separate set of marker-free photos: no clean pixel of a labelled configuration
#   reaches it or this detector (`learned_protocol` in the metrics, from the audit below);
# * `paired_exemplar`: stage 03's earlier method, whose fills come from the *other* training
#   configurations' clean renders: an **upper bound no real rig has** (it needs clean photos of
#   the robot at the labelled poses, with which one would train on them directly);
# * `clean`: the paired clean renders, an oracle no real experiment has (the labels a calibrated
#   camera and the robot model would give: seed 000's prior method).
#
# **The fair protocol.** `learned`, `paired_exemplar` and `clean` (the headline conditions,
# `headline_conditions`) are trained alike: the same steps, schedule and number of images
# (checked after training, `check_alike`), each `headline_seeds` times (seeds `seed`, `seed + 1`,
# ...), and reported as the mean and spread over seeds; a difference inside that spread is
# called so. Every condition validates on its own validation images (a real rig has no clean
# render at a labelled pose), every choice reads the validation split, and the test splits are
# read once, by the final evaluation. When the data has it, every detector is also scored on
# `test_plain`, the test configurations on the uniform background (`test` is cluttered when
# notebook 02's clutter switch is on).
#
# The detector (`kpwork.detector`) is a two-stage network sized for a CPU and trained from
# scratch: a coarse heatmap net on the image at 1/4 scale finds each keypoint within a few pixels
# and scores it; a refinement net on a crop around each estimate gives the sub-pixel position.
# Every error is in pixels of the 640×480 image.
#
# `refine_mode` chooses what the refinement may look at:
#
# * `plain`: the whole crop (heatmap and soft-argmax). Whatever marks the keypoint in the
#   training images (the marker, or the inpainter's fill, which sits exactly on it) is the
#   easiest cue, and on a robot without markers it is gone.
# * `hole`: a disc around every current estimate is blanked, wide enough to hide the marker's
#   inpainting mask wherever the true point lies within `rho` of the estimate; passes with a
#   shrinking `rho` (`hole_rho_px`) walk the estimate in. Outside the mask a marker image, an
#   inpainted one and a clean render are the same pixels, so the training and test pictures
#   are drawn from the same distribution: only the robot around the point can be learned.
#   An optional *wide* stage (`wide_crop_px`, a large downscaled hole crop) first pulls the
#   coarse estimate into the refinement's reach: the coarse net sees whole marked images and
#   is biased on clean ones. The default has none (`wide_crop_px: 0`): an earlier run's pass
#   ablation (below) measured it adding error (learned: 1.73 px without it, 3.63 px with it,
#   2026-12), since at 800 coarse steps the coarse estimate was already well
#   inside the refinement's reach. The steps it took went to the coarse and refine stages.
#
# `passes` chooses the schedule every evaluation below and the speed figure use
# (`detector.apply_passes`). The default is `coarse_only`: on the validation renders of the
# models trained at 450991b and a52e503 (a script outside the notebooks, 2026-12-16), the
# context passes (8, 2) moved the `learned` Panda model from 2.74 to 2.55 px, the `clean` one
# from 0.93 to 1.02 px and the `learned` excavator from 4.32 to 4.30 px, at three times the time
# (43 against 14 ms), and notebook 04 at c6e8dfe measured them costing `learned` 0.17 px and
# `clean` 0.24 px. So only the robots in `refine_robots` train their context stages: the
# excavator, whose detector notebook 05 reads with its refine pass (`detector_passes: no_wide`).
# The Panda detectors train the coarse net alone and refuse any other schedule
# (`detector.coarse_only_trained`); the pass ablation at the end runs where a context stage was
# trained (the paper profile's Panda detectors).

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/04_train_keypoints.yaml)
seed = 0
dataset_root = "data/synthetic/default"
inpainted_root = "data/inpainted/default"
model_dir = "data/models/default"
conditions = ["markers", "telea", "learned", "paired_exemplar", "clean"]
excavator_conditions = ["learned"]
headline_conditions = ["learned", "clean", "paired_exemplar"]
headline_seeds = 1
missing_data = "fail"
max_train_images = 2000
max_val_images = 60
coarse_scale = 0.25
coarse_width = 24
refine_width = 16
crop_px = 256
coarse_steps = 1200
refine_steps = 300
refine_robots = ["excavator"]
batch_coarse = 16
batch_refine = 32
lr = 0.003
coord_weight = 0.2
train_threads = 1
train_workers = 2
time_limit_s = 1800.0
verdict_conditions = ["markers", "telea"]
verdict_step_frac = 0.5
oks_sigmas = [0.025, 0.025, 0.025, 0.025]
distractors = 0
fill_jitter = 1.0
fill_blur_px = 0.3
fill_sharpen = 4.0
coarse_coord_weight = 0.2
refine_mode = "hole"
refine_head = "regress"
refine_scale = 0.375
hole_rho_px = [8, 2]
wide_crop_px = 0
wide_scale = 0.25
wide_rho_px = [32, 8]
wide_steps = 600
passes = "coarse_only"
reuse_models = False
infer_frames = 200
n_show = 8

# %%
import numpy as np
import pandas as pd
import torch

from kpwork import datasets as ds
from kpwork import detector as dt
from kpwork import params, report
from kpwork.fileio import resolve
from kpwork.stages import train_keypoints as st

STEM = "04_train_keypoints"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
stage = report.Stage(STEM, P)
sigmas = list(P.oks_sigmas)
data = {r: resolve(P.dataset_root) / r for r in st.conditions(P)}
conditions, notes = st.available(P, st.conditions(P), data)
splits, split_notes = st.eval_splits(P, data)
heads = [c for c in st.headline(P) if c in conditions["panda"]]
print(stage.describe())
print("\n".join(notes + split_notes) or "every condition and split present")
print(
    "torch",
    torch.__version__,
    "device:",
    "cuda" if torch.cuda.is_available() else "cpu",
    "threads:",
    torch.get_num_threads(),
)

# %% [markdown]
# ## Train every condition
#
# Same network and seed for each; labels are the seed-000 label files (detected marker centres)
# in every condition; only the training images differ. With `fill_jitter` above 0 the coarse
# net's samples, in every condition, have the pixels under their inpainting mask blurred or
# sharpened by a random amount (`detector.jitter_fill`, up to a blur of `fill_blur_px` or an
# unsharp-masking amount of `fill_sharpen`): a learned fill is smoother than the render it stands
# for, and a detector trained on fills otherwise learns their smoothness around every keypoint.
# With `coarse_coord_weight` above 0 the coarse net also learns its decoded sub-cell position
# (`detector.peak_centroid`, what `local_peak` reports). Each stage trains for exactly its steps,
# its learning rate one cycle over them (`torchkit.OneCycle`), on `train_threads` torch threads
# with torch's deterministic algorithms: the same params give the same checkpoints, byte for byte
# (`time_limit_s` only stops a run far slower than expected, with an error, saving nothing).
#
# The headline conditions train `headline_seeds` times each; seed index 0 keeps the checkpoint
# `detector_<robot>_<condition>.pt` that notebooks 05 and 07 read, the others are
# `detector_<robot>_<condition>_seed<k>.pt`. The conditions in `verdict_conditions` (`markers`,
# `telea`) only show that a detector trained on such images fails on the real robot: they train
# `verdict_step_frac` of the steps, enough for errors many times the others', and no headline
# condition may be one of them. With `reuse_models: true` each checkpoint that exists is loaded
# instead, when it was trained with these params on exactly these images and labels (an error
# names what differs). The trainings run `train_workers` at a time, each in its own process on
# `train_threads` threads (`kpwork.keypoint_train`); a checkpoint does not depend on how many run
# beside it.

# %%
ds.seal(
    "test", "test_plain"
)  # training and every choice read the training and validation splits only
jobs = st.jobs(P, conditions, data)
print(f"{len(jobs)} trainings, {P.train_workers} at a time, {P.train_threads} torch thread(s) each")
runs, run_histories, train_wall_s, results = st.train_all(jobs, P.train_workers)
st.check_alike(jobs, results, heads)  # same steps, schedule, settings and images, seed apart
models, histories = st.first_seed(runs), st.first_seed(run_histories)
stage.figure(st.loss_figure({f"{r}/{c}": h for (r, c), h in histories.items()}), "training")

# %% [markdown]
# ### Trained alike, and what each training read
#
# One row per training: its images, steps, schedule and seconds, how many image files it read,
# and how many of those were paired clean renders of a labelled configuration
# (`labelled_clean_read`, from `datasets.recording`). Only `clean` may read them; `learned`
# reading none is what `learned_protocol: unpaired` in the metrics records (its inpainter's
# reads are notebook 03's audit).

# %%
st.fairness_table(results).round(1)

# %% [markdown]
# ### Validation error against steps
#
# The coarse net's mean error (px) on each condition's own validation images every tenth of its
# steps: what the default step counts were chosen from (validation only; the test splits are read
# once, below). Along one run the rate is still annealing, so a point before the end is an upper
# bound on what a training of that many steps reaches.

# %%
st.steps_table(run_histories)

# %% [markdown]
# ## The ablation: every condition on the same markerless test images
#
# Seed 000 reports 2.19 px, 98.75 % < 5 px and 100 % < 10 px (20 configurations, real robot,
# uniform background); the keypoints scored here are those whose marker was detected in the
# paired marker image, against the exact projections. PCK@0.2 uses the robot's bounding box
# (seed 002 §3.4.3), PDJ@0.05 its diagonal (seed 001), OKS AP the per-keypoint sigmas
# `oks_sigmas` with the robot's pixel area as scale. First each training on `test` (and
# `test_plain` when present), then the headline: mean ± std over seeds, each seed's error,
# and whether the difference to `clean` lies inside the spread of seeds (`|Δ| ≤ std_a + std_b`;
# with one seed the spread is not measured, and the table says so: the default profile trains
# one seed, the paper profile three).

# %%
ds.unseal("test", "test_plain")  # the final evaluation: the one reading of the test splits
evaluated = {key: dt.apply_passes(det, P.passes) for key, det in runs.items()}
print(f"passes: {P.passes}; evaluated on {splits}")
truths = {sp: {r: ds.load_truth(data[r], sp) for r in conditions} for sp in splits}
tables, split_preds = {}, {}
for sp in splits:
    tables[sp], split_preds[sp] = st.evaluate_all(evaluated, truths[sp], data, sigmas, sp)
truth, preds = truths["test"], st.first_seed(split_preds["test"])
pd.concat(tables, names=["split"])[st.TABLE_COLUMNS].round(4)

# %%
summaries = {sp: st.seed_summary(t) for sp, t in tables.items()}
print("\n".join(st.headline_sentences(summaries, heads)))
st.headline_table(summaries, heads).round(4)

# %% [markdown]
# ### Does the detector read the robot, or the marks on its training images?
#
# Each model on 100 of its own training images and on the paired clean renders of the same
# configurations, against the same labels (a diagnostic after training: it reads clean renders
# no condition trained on). A gap means the model relies on something the clean robot does not
# show.

# %%
evaluated_first = st.first_seed(evaluated)
gaps = st.training_gaps(evaluated_first, data, P.inpainted_root)
gaps.round(3)

# %% [markdown]
# Per keypoint, for each Panda condition (seed index 0), with the mean residual (bias, x and y):
# the part of the error that is the same on every image (`bias_px` in the metrics: the length of
# each keypoint's bias, averaged).

# %%
names = ds.load_manifest(data["panda"])["keypoint_names"]
st.keypoint_tables(preds, truth["panda"], names, "panda", conditions["panda"]).round(3)

# %% [markdown]
# ## Seed 000's 20 configurations (its Fig. 5)
#
# The evaluation split: 20 configurations spread over the planar workspace, clean images; green
# circles are the true keypoints, red dots the `learned` detector's predictions (seed index 0).

# %%
best = st.best_condition(models, conditions["panda"])
shown, titles, e_err = st.eval_panels(evaluated_first["panda", best], data["panda"], P.n_show)
stage.figure(report.image_grid(shown, titles, cols=4), "eval20")
pd.Series(e_err).round(3)

# %% [markdown]
# ## Detection along a continuous motion (its Fig. 6)

# %%
fig, t_err = st.trajectory(evaluated_first["panda", best], data["panda"], names)
stage.figure(fig, "trajectory")
pd.Series(t_err).round(3)

# %% [markdown]
# ## Failure cases
#
# The test images where each condition's worst keypoint error is largest.

# %%
fails, titles = st.failure_panels(preds, truth["panda"], conditions["panda"])
stage.figure(report.image_grid(fails, titles, cols=4), "failures")

# %% [markdown]
# ## Inference speed
#
# Median over `infer_frames` frames at batch 1, 640×480 RGB in, (K, 3) out: downscaling, the
# networks of the `passes` schedule, decoding, all on this CPU.

# %%
det = evaluated_first["panda", best]
torch.set_num_threads(max(1, torch.get_num_threads()))
infer_ms, times = st.infer_ms(det, truth["panda"][0], P.infer_frames)
print(f"median {infer_ms:.1f} ms per frame, p95 {np.percentile(times, 95):.1f} ms")

# %% [markdown]
# ## Which stage buys what: pass schedules
#
# Hole mode's passes can change without retraining (training drew the estimate error over each
# schedule's range). The `learned` and `clean` Panda models on the validation images (this
# study chooses the `passes` param, so it never reads the test splits): the coarse net alone,
# each context stage alone after it, the configured passes, and passes halving rho over each
# stage's trained range; the time is the batch-1 median over 50 frames. It runs only where the
# Panda's context stages were trained (`refine_robots`); otherwise the table is empty.

# %%
abl_rows = st.passes_study(models, data["panda"])  # a choice (the passes param): validation only
ablation = pd.DataFrame(abl_rows)
ablation.set_index(["condition", "schedule"])[st.ABLATION_COLUMNS].round(3) if len(
    ablation
) else ablation

# %% [markdown]
# ## Metrics
#
# `err_mean_px_<condition>` is the mean over the condition's seeds (`_std` their spread, `_seed<k>`
# each seed where there are several), `_plain` on `test_plain`, `_excavator` for the excavator;
# `paired_exemplar` is the upper bound no real rig has, `clean` the oracle.
# `learned_over_clean_err_ratio` divides the two means (trained alike), and
# `learned_vs_clean_spread` says whether their difference lies inside the spread of seeds.

# %%
metrics = st.stage_metrics(
    tables, runs, gaps, train_wall_s, infer_ms, abl_rows, e_err, t_err, results, heads
)
doc = stage.finish(metrics)
report.comparison_table(doc)

# %% [markdown]
# ## Conclusions
#
# The default profile at 3a54597 (2026-12-24, clutter on, one seed): under the protocol a real
# rig could follow, `learned` missed the Panda's keypoints by 22.84 px on average on the
# cluttered test split (19.64 px on `test_plain`, median 3.81 px; within 5 px 0.58), against
# 1.29 px for the `paired_exemplar` upper bound and 0.82 px for `clean`, trained alike. The
# section "Does the detector read the robot" says why: `learned` finds its keypoints on its
# own training images to 1.12 px and misses them by 22.8 px on their clean renders, as TELEA's
# detector does (0.93 against 17.0 px). It learned the fills, which notebook 03 measures as
# 1.94 dB better than TELEA's and 8.64 dB short of the paired upper bound. Seed 000's ratio to
# `clean` (1.002 with paired fills) is 28.0 here; with one seed its spread is not measured,
# but it is far outside the 2-7 % measured between trainings before. The excavator, whose
# markers are small against its links, fares better: 3.14 px, OKS AP 0.924. Seed 000's 2.19
# px on real photos came with LaMa. Fills at decoy sites along the links do not help
# (`experiments/decoy_fills.py`, docs/findings/fair-protocol.md): the error is the end
# effector's, lost in nine clean validation renders of ten, whose marker hides the hand that
# the detector never sees clean at a labelled pose. Filling the clean image itself at the
# predicted keypoints before reading it (`experiments/test_time_fill.py`) halves the mean
# error on the clean validation renders (22.5 → 11.3 px) and stalls there: the detector finds
# its keypoint at the hole. A fill that paints the hand, or markers that leave each
# keypoint's feature in view, is what the claim needs.
