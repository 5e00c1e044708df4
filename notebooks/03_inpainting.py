# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 03 · Inpainting the markers away
#
# Seed 000 removes its ArUco markers with LaMa (big-lama fine-tuned on marker-free photographs of
# the robot, 80 epochs, batch 30) so that the keypoint detector never sees a marker, and could
# judge the result only by eye. Stage 02 rendered every marker image together with the clean
# image of the same configuration, so here inpainting quality is *measured*: inside the mask
# (PSNR, SSIM, L1 against the clean render) and in a ring just outside it, where seams show.
#
# Seed 000's premise is that the robot cannot be photographed without its markers at the
# labelled poses: LaMa learns from a *separate* set of marker-free photographs. The methods
# follow that protocol, and one does not:
#
# - `telea`, `ns`: OpenCV's `cv2.inpaint` (TELEA, Navier-Stokes), the baselines; they read the
#   marker image and its mask only.
# - `learned`, the fair one: a small LaMa-like network (fast Fourier convolution residual blocks
#   at 1/4 resolution, skip connections) trained from scratch on the `unpaired` split alone
#   (marker-free renders at configurations disjoint from every labelled split, no labels),
#   with marker-shaped masks it places itself: the shapes of the labelled training split's real
#   masks, rotated and scaled at random, about the labelled markers' centres. No clean pixel of
#   a labelled configuration reaches its training or its fills (`tests/test_stage_inpainting.py`
#   enumerates what it reads).
# - `paired_exemplar`, **the upper bound: it needs paired clean photos at labelled poses, which
#   no real rig has**: the same network trained with the real marker masks over the training
#   split's paired clean renders, reading an exemplar fill taken from those renders and aligned
#   by the markers detected in their marker images.
#
# Both nets train for the same `train_steps` with a masked L1 plus image-gradient loss and work
# on crops around each mask, so their cost follows the masks, not the image. No pretrained
# weights can be downloaded here; seed 000 fine-tuned, we train.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/03_inpainting.yaml)
seed = 0
dataset_root = "data/synthetic/default"
robots = ["panda", "excavator"]
out_root = "data/inpainted/default"
model_path = "data/models/default/inpainter.pt"
paired_model_path = "data/models/default/inpainter_paired.pt"
methods = ["telea", "ns", "learned", "paired_exemplar"]
net_width = 16
net_blocks = 4
net_scale = 0.25
crop_px = 160
train_steps = 1500
batch = 16
lr = 0.002
grad_weight = 0.5
train_threads = 2
time_limit_s = 1800.0
reuse_model = False
random_patches_per_image = 2
real_mask_frac = 1.0
placement = "centres"
placement_jitter_px = 20.0
placed_masks_per_image = 4
exemplar = True
max_train_images = 3000
telea_radius_px = 3.0
ring_px = 4
eval_split = "test"
workers = 2
overwrite = True
bench_images = 40
n_show = 4

# %%
import os

import numpy as np
import pandas as pd
import torch

from kpwork import datasets as ds
from kpwork import params, report
from kpwork.fileio import resolve
from kpwork.stages import inpainting as st

STEM = "03_inpainting"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
stage = report.Stage(STEM, P)
robots = list(P.robots)
methods = list(P.methods)
src = {r: resolve(P.dataset_root) / r for r in robots}
rng = np.random.default_rng(P.seed)  # paired_exemplar's draws
rng_fair = np.random.default_rng([P.seed, 1])  # learned's draws
print(stage.describe())
print(
    "torch",
    torch.__version__,
    "device:",
    "cuda" if torch.cuda.is_available() else "cpu",
    "threads:",
    torch.get_num_threads(),
)

# %% [markdown]
# ## Training data of `learned`: unpaired images, placed masks
#
# Patches of the `unpaired` split's images (its last 64 held out for the validation curve),
# `placed_masks_per_image` per image, each about a marker-shaped mask placed on it
# (`kpwork.inpaint.placement`): a region of one of the labelled training split's real masks,
# rotated by up to 180° and scaled by 0.8-1.25, centred `placement_jitter_px` (a Gaussian
# spread) about a detected marker centre of the training split drawn at random. The unpaired
# configurations differ, so a mask lands on the robot where its parts usually are, sometimes
# beside it. `placement` was chosen on the validation split (docs/findings/fair-inpainting.md).
# A real rig has all of this: photographs with markers (their masks and detections) and
# photographs without, at other poses.

# %%
ds.seal("test")  # the training and its choices read the training and validation splits only
fair_cfg = st.net_config(P, paired=False)
fair = st.fair_training_data(P, src, rng_fair)
stage.figure(
    report.image_grid(st.placed_examples(fair, rng_fair), cols=8, width_in=14), "placed_masks"
)

# %% [markdown]
# ## Training data of `paired_exemplar` (upper bound): paired clean patches, real masks
#
# Patches of the training split's *clean* images, one around each labelled marker and a few
# around random robot pixels. A share `real_mask_frac` of the samples takes the inpainting mask
# the markers put on that configuration (the clean render is the truth under it), the others a
# random quadrilateral, stroke or box. With `exemplar: true` the net also reads an *exemplar
# fill* (`kpwork.exemplar`): the bank keeps the training split's clean renders, and for each
# marker compares the unmasked ring around the mask, in the marker's frame fixed by its detected
# corners, with every training marker of the same id, and pastes the mean of the four best,
# warped by the homography between the markers' corners (a training image never reads its own
# render). Both steps need the clean photograph of each labelled pose: this is the upper bound,
# not a method a rig could run.

# %%
if "paired_exemplar" in methods:
    paired_cfg = st.net_config(P)
    paired = st.training_data(P, src, rng)
    stage.figure(
        report.image_grid(st.mask_examples(paired, st.patch_size(P), rng), cols=8, width_in=14),
        "training_masks_paired_exemplar",
    )

# %% [markdown]
# ## Training
#
# One-cycle AdamW for exactly `train_steps` steps, the same for both nets (the rate follows the
# step count alone, `nn.OneCycle`) on `train_threads` torch threads with torch's deterministic
# algorithms, so the same params give the same checkpoints, byte for byte, on any machine;
# `time_limit_s` only guards against a run far slower than expected (it stops the stage with an
# error and saves nothing). On CPU unless CUDA is present. With `reuse_model: true` the
# checkpoints are loaded instead, when trained with these params on as many patches (an error
# names what differs). The validation curve is the mean L1 (grey levels) inside fixed random
# masks on fixed validation patches (`learned`: held-out unpaired images; `paired_exemplar`: the
# validation split's clean renders).

# %%
model, history = st.train_or_reuse(P, fair_cfg, fair, P.model_path)
fig, val = st.training_figure(history)
stage.figure(fig, "training")
if "paired_exemplar" in methods:
    paired_model, paired_history = st.train_or_reuse(P, paired_cfg, paired, P.paired_model_path)
    fig, paired_val = st.training_figure(paired_history)
    fig.axes[0].set_title("paired_exemplar (upper bound): training loss and validation")
    stage.figure(fig, "training_paired_exemplar")

# %% [markdown]
# Validation L1 of `learned` against steps (along one run the rate is still annealing, so a
# point before the end is an upper bound on what a training of that many steps reaches):

# %%
val.assign(steps=val.step + 1).set_index("steps")[["val_l1_mask"]].round(3).T

# %% [markdown]
# ## Inpaint every split with every method
#
# Each method writes a full inpainted copy of each dataset (images replaced, labels and COCO file
# copied, checksums in its manifest) for the training stage.

# %%
ds.unseal("test")  # every split is inpainted; the test split is scored once, below
out = st.inpaint_all(P, src, methods)
print({r: [str(p) for p in out[r].values()] for r in robots})

# %% [markdown]
# ## How close to the truth?
#
# Each method against the clean render on the `eval_split` images, inside the mask and in the
# `ring_px` ring outside it (outside the mask every method returns the input unchanged, so the
# ring measures only how the fill meets its surroundings in SSIM's window).

# %%
scores = pd.concat(
    [st.score_split(src[r], out[r], P.eval_split, P.ring_px).assign(robot=r) for r in robots],
    ignore_index=True,
)
scores.assign(method=scores.method.map(st.label)).groupby(["robot", "method"], sort=False)[
    ["psnr_mask_db", "ssim_mask", "l1_mask", "psnr_ring_db", "ssim_ring", "l1_ring"]
].mean().round(3)

# %% [markdown]
# Where each fill sits: the displacement (x, y) of the clean render that best matches
# the fill inside the mask (positive: the fill shows the robot moved right / down), a
# least-squares fit over the first 60 test images (`kpwork.inpaint.fill_offset`). A
# symmetric blur reads none. A detector trained on the fill learns its displacement (moving
# the fill by half a pixel moved the detector's bias by about as much, in an experiment on
# 2026-12-17), so a displaced fill would cost accuracy on markerless images. Until
# 2026-12-17 this was the minimum of an L1 surface over bilinearly shifted clean renders,
# and every learned fill read about half a pixel off, in directions that differed between
# robots and trainings: the shift's own interpolation blurred the truth towards the fill,
# and a Gaussian blur of the clean renders read (−0.35, −0.38) px with it. TELEA's and NS's
# fills are left out: smooth, they fix no displacement (TELEA's fit leaves its ±3 px
# range).

# %%
net_out = {
    r: {m: d for m, d in out[r].items() if m in st.NET_METHODS} for r in robots
}  # a smooth fill matches no displacement best
offsets = {r: st.fill_offsets(src[r], net_out[r], P.eval_split) for r in robots}
st.offsets_table(offsets).round(3)

# %%
for r in robots:
    imgs, titles = st.comparison_panels(src[r], out[r], P.eval_split, P.n_show)
    stage.figure(
        report.image_grid(imgs, titles, cols=len(methods) + 4, width_in=16), f"comparison_{r}"
    )

# %% [markdown]
# ## Speed
#
# Images per second at 640×480 (reading and writing excluded) on `bench_images` marker images,
# in this process with every core available to torch. With `exemplar: true` the
# `paired_exemplar` time includes the exemplar bank's search and paste for every marker; the bank
# itself is built (the training split's renders read and seen in their markers' frames) before
# the clock starts, as a model is loaded. `learned` reads no map.

# %%
torch.set_num_threads(max(1, os.cpu_count()))
nets = {"learned": model, "paired_exemplar": paired_model if "paired_exemplar" in methods else None}
ips = {
    m: st.speed(src[robots[0]], P.eval_split, m, nets.get(m), P.bench_images, P.telea_radius_px)
    for m in methods
}
pd.Series(ips, name="images_per_s").rename(st.label).round(1)

# %% [markdown]
# ## Metrics

# %%
metrics = st.stage_metrics(
    scores,
    ips,
    offsets,
    model,
    paired.exemplar_s if "paired_exemplar" in methods else 0.0,
    len(fair.patches),
    len(methods),
    (paired_model, len(paired.patches)) if "paired_exemplar" in methods else None,
    {
        "learned_protocol": "unpaired",
        "learned_placement": P.placement,
        "n_unpaired_images": sum(fair.n_unpaired.values()),
    },
)
doc = stage.finish(metrics)
report.comparison_table(doc)

# %% [markdown]
# ## Conclusions
#
# `learned` is the method a real rig can run: it never saw a clean photograph of a labelled
# pose, only marker-free images at other poses and the labelled images' masks and marker
# detections. `paired_exemplar` is **the upper bound, which needs paired clean photos at
# labelled poses that no real rig has**: its exemplars are the robot's own parts at nearby
# configurations, aligned by the markers' corners, so its fills come close to a copy of the
# truth. The gap between the two (`psnr_gap_paired_exemplar_over_learned_db`) is what the pairs
# bought; the gain of `learned` over TELEA (`psnr_gain_learned_over_telea_db`) is what learning
# from unpaired images buys.
#
# On a default-format Panda subset with clutter (160 training, 30 validation, 150 unpaired
# images; 300 steps per net; docs/findings/fair-inpainting.md), the validation split's mask
# PSNR was 13.9 dB for `learned` with masks placed about the labelled marker centres (12.7 dB
# on robot-like pixels found from the image alone, 11.8 dB anywhere), 12.6 dB for TELEA, and
# 23.2 dB for the paired upper bound: placing the masks where markers sit is what chose
# `placement: centres`. At the full 1500 steps `learned` reached 16.1 dB, 3.5 dB above TELEA
# (the workbook's bar is 3 dB), where the paired upper bound gained 10.5 dB on the same images
# after 300 steps. Notebook 04 trains a detector on each fill.
#
# The default profile at 0183aaf (2026-12-23) on the test split: `learned` 17.37 dB in the
# masks, 1.94 dB above TELEA (the 3 dB bar is not met there), `paired_exemplar` 26.01 dB. In
# notebook 04 the Panda's detector trained on the `learned` fills found its keypoints on them
# and missed them on the clean robot: a fill that differs from the robot where every keypoint
# sits marks the keypoints (docs/findings/fair-protocol.md).
