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
dataset_root = 'data/synthetic/default'
robots = 'panda, excavator'
out_root = 'data/inpainted/default'
model_path = 'data/models/default/inpainter.pt'
methods = 'telea, ns, learned'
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
eval_split = 'test'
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
from kpwork import inpaint as ip
from kpwork import inpaint_stage as st
from kpwork import params, report
from kpwork import torchkit as knn
from kpwork.fileio import resolve

STEM = "03_inpainting"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
stage = report.Stage(STEM, P)
robots = params.parse_list(P.robots, str)
methods = params.parse_list(P.methods, str)
src = {r: resolve(P.dataset_root) / r for r in robots}
rng = np.random.default_rng(P.seed)
print(stage.describe())
print("torch", torch.__version__, "device:", "cuda" if torch.cuda.is_available() else "cpu", "threads:", torch.get_num_threads())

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
import time

ds.seal("test")  # the training and its choices read the training and validation splits only
net_cfg = ip.NetConfig(width=P.net_width, blocks=P.net_blocks, crop_px=P.crop_px, scale=P.net_scale, exemplar=P.exemplar)
size = P.crop_px + 16
t0 = time.perf_counter()
banks = {r: st.exemplar_bank(src[r]) for r in robots} if P.exemplar else {}  # the whole split, as the fills read
tp = [st.training_patches(src[r], "train", size, rng, P.random_patches_per_image, P.max_train_images, with_masks=True,
                          map_scale=P.net_scale, bank=banks.get(r)) for r in robots]
patches, patch_masks = np.concatenate([t[0] for t in tp]), np.concatenate([t[1] for t in tp])
patch_maps = np.concatenate([t[2] for t in tp]) if P.exemplar else None
exemplar_s = time.perf_counter() - t0 if P.exemplar else 0.0
print({r: f"{len(b)} training markers" for r, b in banks.items()}, f"patches and maps in {exemplar_s:.0f} s")
del tp, banks
val_patches = np.concatenate([st.training_patches(src[r], "val", size, rng, 0, 64) for r in robots])
show_masks = [ip.random_mask(rng, size) for _ in range(8)]
shown = [np.where(m[..., None], 255, p).astype(np.uint8) for p, m in zip(patches[rng.integers(0, len(patches), 8)], show_masks, strict=True)]
print(f"{len(patches)} training patches, {len(val_patches)} validation patches of {size}x{size}")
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
tcfg = ip.TrainConfig(steps=P.train_steps, batch=P.batch, lr=P.lr, grad_weight=P.grad_weight,
                     seed=P.seed, threads=P.train_threads, val_every=max(1, P.train_steps // 12),
                     real_mask_frac=P.real_mask_frac)
model_path = resolve(P.model_path)
if P.reuse_model:  # re-measure a trained model: the checkpoint must match these params
    model = ip.load_trained(model_path, net_cfg, tcfg, len(patches))
    history = model.meta.get("history", [])
    print(f"reusing {model_path} (trained with these params; not retrained; rate: {knn.trained_schedule(model.meta)})")
else:
    model, history = ip.train(patches, val_patches, net_cfg, tcfg, checkpoint=model_path, patch_masks=patch_masks,
                              patch_maps=patch_maps, time_limit_s=P.time_limit_s)
hist = pd.DataFrame(history) if history else pd.DataFrame({"step": [], "l1_mask": []})
print(f"{model.meta['steps_done']} of {model.meta['steps_planned']} steps in {model.timing.get('train_s', float('nan')):.0f} s; checkpoint {model_path}")
ax = report.line_plot(hist.assign(step=hist.step // 50 * 50), "step", ["l1_mask"], "step", "L1 in mask (grey levels)", "training loss (batch) and validation")
val = (hist.dropna(subset=["val_l1_mask"]) if "val_l1_mask" in hist  # none in a reused
       else pd.DataFrame({"step": [], "val_l1_mask": []}))  # checkpoint older than its history
ax.plot(val.step, val.val_l1_mask, "ks-", label="validation")
ax.legend(fontsize=8)
stage.figure(ax.figure, "training")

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
out = {r: {m: resolve(P.out_root) / r / m for m in methods} for r in robots}
for r in robots:
    for m in methods:
        st.inpaint_dataset(src[r], out[r][m], m, model_path if m == "learned" else None,
                           P.telea_radius_px, P.workers, P.overwrite)
print({r: [str(p) for p in out[r].values()] for r in robots})

# %% [markdown]
# ## How close to the truth?
#
# Each method against the clean render on the `eval_split` images, inside the mask and in the
# `ring_px` ring outside it (outside the mask every method returns the input unchanged, so the
# ring measures only how the fill meets its surroundings in SSIM's window).

# %%
scores = pd.concat([st.score_split(src[r], out[r], P.eval_split, P.ring_px).assign(robot=r) for r in robots], ignore_index=True)
scores.groupby(["robot", "method"])[["psnr_mask_db", "ssim_mask", "l1_mask", "psnr_ring_db", "ssim_ring", "l1_ring"]].mean().round(3)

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
learned_out = {r: {m: d for m, d in out[r].items() if m == "learned"} for r in robots}  # a smooth fill matches no displacement best
offsets = {r: st.fill_offsets(src[r], learned_out[r], P.eval_split) for r in robots}
pd.DataFrame([{"robot": r, "method": m, "dx_px": d[0], "dy_px": d[1]} for r, o in offsets.items() for m, d in o.items()]).round(3)

# %%
for r in robots:
    ids = [rec["id"] for rec in st.load_manifest(src[r])["images"][P.eval_split][:P.n_show]]
    imgs, titles = st.comparison_crops(src[r], out[r], P.eval_split, ids)
    stage.figure(report.image_grid(imgs, titles, cols=len(methods) + 4, width_in=14), f"comparison_{r}")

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
ips = {m: st.speed(src[robots[0]], P.eval_split, m, model if m == "learned" else None, P.bench_images, P.telea_radius_px) for m in methods}
pd.Series(ips, name="images_per_s").round(1)

# %% [markdown]
# ## Metrics

# %%
metrics = st.summarize(scores)
metrics.update({f"inpaint_images_per_s_{m}": v for m, v in ips.items()})
for r, o in offsets.items():
    for m, (dx, dy) in o.items():
        metrics.update({f"fill_offset_x_px_{m}_{r}": dx, f"fill_offset_y_px_{m}_{r}": dy})
metrics.update(train_s=model.timing.get("train_s", float("nan")), steps_planned=model.meta["steps_planned"],
               steps_done=model.meta["steps_done"], exemplar_s=exemplar_s,
               n_train_patches=len(patches), n_scored_images=len(scores) // len(methods))
doc = stage.finish(metrics)
report.comparison_table(doc)
