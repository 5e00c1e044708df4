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
# Methods: OpenCV's `cv2.inpaint` (TELEA, Navier-Stokes) as baselines, and a small LaMa-like
# network (fast Fourier convolution residual blocks at 1/4 resolution, skip connections), trained
# here from scratch on the training split's clean images with random masks (marker-like
# quadrilaterals, thick strokes, boxes) and a masked L1 plus image-gradient loss. It works on
# crops around each mask and pastes the result back, so its cost follows the masks, not the
# image. No pretrained weights can be downloaded here; seed 000 fine-tuned, we train.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/03_inpainting.yaml)
seed = 0
dataset_root = "data/synthetic/default"
robots = "panda, excavator"
out_root = "data/inpainted/default"
model_path = "data/models/default/inpainter.pt"
methods = "telea, ns, learned"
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
robots = params.parse_list(P.robots, str)
methods = params.parse_list(P.methods, str)
src = {r: resolve(P.dataset_root) / r for r in robots}
rng = np.random.default_rng(P.seed)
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
# ## Training data: clean patches and random masks
#
# Patches of the training split's *clean* images, one around each labelled marker (where the
# masks will be) and a few around random robot pixels, `crop_px` plus a margin for random
# shifts. The masks are drawn afresh at every step: a share `real_mask_frac` of the samples
# takes the inpainting mask the markers put on that configuration (the clean render is the
# truth under it; the test split's masks are never seen), the others, and every sample whose crop
# holds no marker mask, a random quadrilateral, stroke or box. A real rig would have marker-free images at other configurations, with the
# markers' masks on the same links.

# %% [markdown]
# With `exemplar: true` the net also reads an *exemplar fill* beside the mask
# (`kpwork.exemplar`). A marker is a fiducial as well as an occluder: its detected corners fix
# the plane of the part it sits on, so in the marker's own frame that part looks about the same
# in every configuration. The exemplar bank keeps the training split's clean renders; for each
# marker of an image it compares the unmasked ring around the mask, in the marker's frame, with
# every training marker of the same id (after a per-channel gain and offset fitted in closed
# form), and pastes the mean of the four best, warped by the homography between the markers'
# corners. A training image never reads its own configuration's render (leave-one-out), so the
# net learns to correct the exemplar as it will have to on images whose renders the bank
# lacks. The bank and the training patches' exemplar maps are made before the training clock
# starts (`exemplar_s`).

# %%
ds.seal("test")  # the training and its choices read the training and validation splits only
net_cfg = st.net_config(P)
data = st.training_data(P, src, rng)  # the exemplar banks hold the whole split, as the fills read
shown = st.mask_examples(data, st.patch_size(P), rng)
stage.figure(report.image_grid(shown, cols=8, width_in=14), "training_masks")

# %% [markdown]
# ## Training
#
# One-cycle AdamW for exactly `train_steps` steps (the rate follows the step count alone,
# `nn.OneCycle`) on `train_threads` torch threads with torch's deterministic algorithms, so the
# same params give the same checkpoint, byte for byte, on any machine; `time_limit_s` only guards
# against a run far slower than expected (it stops the stage with an error and saves nothing).
# On CPU unless CUDA is present. With `reuse_model: true` the checkpoint is loaded instead, when it was trained with
# these params on as many patches (an error names what differs): a rerun that only re-measures. The validation curve is the mean L1 (grey levels) inside fixed masks on fixed
# validation patches.

# %%
model, history = st.train_or_reuse(
    P, net_cfg, data
)  # reuse_model: the checkpoint must match these params
fig, val = st.training_figure(history)
stage.figure(fig, "training")

# %% [markdown]
# Validation L1 against steps, what `train_steps` was chosen from (along one run the rate is
# still annealing, so a point before the end is an upper bound on what a training of that many steps
# reaches):

# %%
val.assign(steps=val.step + 1).set_index("steps")[["val_l1_mask"]].round(3).T

# %% [markdown]
# ## Inpaint every split with every method
#
# Each method writes a full inpainted copy of each dataset (images replaced, labels and COCO file
# copied, checksums in its manifest) for the training stage.

# %%
ds.unseal("test")  # every split is inpainted; the test split is scored once, below
out = st.inpaint_all(P, src, methods, resolve(P.model_path))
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
scores.groupby(["robot", "method"])[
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
learned_out = {
    r: {m: d for m, d in out[r].items() if m == "learned"} for r in robots
}  # a smooth fill matches no displacement best
offsets = {r: st.fill_offsets(src[r], learned_out[r], P.eval_split) for r in robots}
st.offsets_table(offsets).round(3)

# %%
for r in robots:
    imgs, titles = st.comparison_panels(src[r], out[r], P.eval_split, P.n_show)
    stage.figure(
        report.image_grid(imgs, titles, cols=len(methods) + 4, width_in=14), f"comparison_{r}"
    )

# %% [markdown]
# ## Speed
#
# Images per second at 640×480 (reading and writing excluded) on `bench_images` marker images,
# in this process with every core available to torch. With `exemplar: true` the learned
# method's time includes the exemplar bank's search and paste for every marker; the bank itself
# is built (the training split's renders read and seen in their markers' frames) before the
# clock starts, as a model is loaded.

# %%
torch.set_num_threads(max(1, os.cpu_count()))
ips = {
    m: st.speed(
        src[robots[0]],
        P.eval_split,
        m,
        model if m == "learned" else None,
        P.bench_images,
        P.telea_radius_px,
    )
    for m in methods
}
pd.Series(ips, name="images_per_s").round(1)

# %% [markdown]
# ## Metrics

# %%
metrics = st.stage_metrics(
    scores, ips, offsets, model, data.exemplar_s, len(data.patches), len(methods)
)
doc = stage.finish(metrics)
report.comparison_table(doc)
