"""Detector trainings as jobs: every (robot, condition) detector trained in its own process,
several at once (notebook 04's trainings, and the experiments beside it).

Each job loads its own training and validation images, trains with
:func:`kpwork.detector.train` on ``tcfg.threads`` torch threads and saves its checkpoint;
the caller loads the checkpoints. A training's result depends only on its inputs, its
``TrainConfig`` (the thread count included) and its seed, never on how many jobs run beside
it or in which process (``tests/test_keypoint_train.py`` compares the checkpoints' bytes).
On this workbook's 2-core machine two one-thread trainings side by side did about 1.5 times
the steps per second of one two-thread training (``docs/findings/training-time.md``): the
small convolutions of these nets do not keep two threads busy.

Library, not stage glue: it reads no params and trains on any dataset folders (the
experiments beside notebook 04 run it too); notebook 04's settings from its params are
``net_kwargs`` and ``train_config`` of :mod:`kpwork.stages.train_keypoints`.

Why not torch.multiprocessing or a trainer library: :mod:`kpwork.parallel` already gives
ordered results, error reports naming the job, and the Dask path; a job here is one call of
an ordinary function.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from . import datasets as ds
from . import detector as dt
from . import parallel as par
from . import torchkit as knn


@dataclass(frozen=True)
class Job:
    """One detector to train (or to reuse, when ``reuse`` and its checkpoint matches).

    cfg_kw : :class:`kpwork.detector.DetectorConfig` fields other than ``n_keypoints``,
    ``image_hw`` and ``hole_radius_px``, which come from the job's own data.
    """

    robot: str
    condition: str
    dataset: str  # the robot's synthetic dataset (labels, masks, validation renders)
    images: str  # the training images' folder (the condition's)
    checkpoint: str
    cfg_kw: dict
    tcfg: dt.TrainConfig
    max_train_images: int | None = None
    max_val_images: int | None = None
    fill_masks: bool = False  # load the training masks (``TrainConfig.fill_jitter`` > 0)
    reuse: bool = False
    time_limit_s: float = float("inf")
    extra: dict = field(default_factory=dict)
    # the validation images' folder, with the validation split's seed-000 labels: the
    # condition's own (a real rig has no clean render at a labelled pose); None: the
    # dataset's paired clean renders ``<dataset>/val/clean``
    val_images: str | None = None
    seed_index: int = 0  # which of the condition's trainings (its seed is ``tcfg.seed``)

    @property
    def key(self) -> tuple[str, str]:
        return self.robot, self.condition

    @property
    def run_key(self) -> tuple[str, str, int]:
        return self.robot, self.condition, self.seed_index


LABELLED_SPLITS = tuple(s for s in ds.SPLITS if s != "unpaired")


def labelled_clean_reads(paths, dataset) -> list[str]:
    """The paths among ``paths`` that are paired clean renders of a labelled configuration:
    ``<dataset>/<split>/clean/...`` for a split other than ``unpaired`` (what the ``learned``
    condition may never read)."""
    root = Path(dataset).resolve()
    out = []
    for p in paths:
        q = Path(p).resolve()
        try:
            rel = q.relative_to(root).parts
        except ValueError:
            continue
        if len(rel) >= 3 and rel[0] in LABELLED_SPLITS and rel[1] == "clean":
            out.append(str(p))
    return out


def detector_config(cfg_kw: dict, dataset, uv_shape, image_hw) -> dt.DetectorConfig:
    """The network config for a dataset's images of ``image_hw`` with ``uv_shape[1]``
    keypoints (a hole-mode net's hole radii from the dataset's marker footprints)."""
    kw = dict(cfg_kw)
    if kw.get("hole"):
        kw["hole_radius_px"] = tuple(ds.footprint_radius(Path(dataset)))
    return dt.DetectorConfig(n_keypoints=int(uv_shape[1]), image_hw=tuple(image_hw), **kw)


def run_job(job: Job) -> dict:
    """Train (or reuse) one detector; its checkpoint is at ``job.checkpoint`` after.

    Returns robot, condition, checkpoint, reused, n_images, steps_planned, steps_done,
    train_s and the training history."""
    # a job reads the training and validation splits only, in any process; every image path
    # it reads is kept for the audit of what a condition's training touched
    with ds.sealed("test", "test_plain"), ds.recording() as seen:
        data = Path(job.dataset)
        imgs, uv, vis = ds.load_labelled(data, Path(job.images), "train", job.max_train_images)
        val_dir = Path(job.val_images) if job.val_images else data / "val" / "clean"
        val = ds.load_labelled(data, val_dir, "val", job.max_val_images)
        cfg = detector_config(job.cfg_kw, job.dataset, uv.shape, imgs.shape[1:3])
        if job.reuse and Path(job.checkpoint).exists():
            det = dt.load_trained(job.checkpoint, cfg, job.tcfg, imgs, uv, vis, robot=job.robot)
            history, reused = det.meta.get("history", []), True
        else:
            masks = ds.load_masks(data, "train", job.max_train_images) if job.fill_masks else None
            det, history = dt.train(
                imgs,
                uv,
                vis,
                *val,
                cfg,
                job.tcfg,
                progress=False,
                checkpoint=job.checkpoint,
                masks=masks,
                time_limit_s=job.time_limit_s,
                robot=job.robot,
            )
            reused = False
    clean = labelled_clean_reads(seen, data)
    return {
        "robot": job.robot,
        "condition": job.condition,
        "seed_index": job.seed_index,
        "seed": job.tcfg.seed,
        "checkpoint": job.checkpoint,
        "reused": reused,
        "n_images": len(imgs),
        "n_read": len(seen),
        "labelled_clean_reads": len(clean),
        "labelled_clean_examples": clean[:3],
        "steps_planned": det.meta["steps_planned"],
        "steps_done": det.meta["steps_done"],
        "train_s": det.timing.get("train_s"),
        "coarse_s": det.timing.get("coarse_s"),
        "schedule": knn.trained_schedule(det.meta),
        "history": history,
    }


def run_jobs(jobs: list[Job], workers: int = 1, progress: bool = True) -> list[dict]:
    """:func:`run_job` for every job, ``workers`` at a time (the longest first, so that the
    short ones fill in beside them), the results in the jobs' order."""
    total = [j.tcfg.coarse_steps + j.tcfg.refine_steps + j.tcfg.wide_steps for j in jobs]
    order = sorted(range(len(jobs)), key=lambda i: -total[i])
    out: list[dict | None] = [None] * len(jobs)
    it = par.imap_ordered(
        run_job,
        [jobs[i] for i in order],
        workers=min(workers, len(jobs)),
        chunksize=1,
        scheduler="",
    )
    for i, res in zip(order, it, strict=True):
        out[i] = res
        if progress:
            how = "reused" if res["reused"] else f"{res['train_s']:.0f} s"
            seed = f" seed {res['seed_index']}" if res["seed_index"] else ""
            print(
                f"{res['robot']}/{res['condition']}{seed}: {res['n_images']} images, "
                f"{res['steps_done']} of {res['steps_planned']} steps, {how}",
                flush=True,
            )
    return out


def with_threads(tcfg: dt.TrainConfig, threads: int) -> dt.TrainConfig:
    """``tcfg`` on ``threads`` torch threads."""
    return dataclasses.replace(tcfg, threads=int(threads))
