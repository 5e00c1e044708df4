import hashlib
import json
import shutil
from pathlib import Path

import pytest

from kpwork import datasets as ds
from kpwork import detector as dt
from kpwork import keypoint_train as kt
from kpwork import parallel as par
from kpwork.robots import load_spec
from kpwork.stages import train_keypoints as tk


@pytest.fixture(scope="module")
def panda(tmp_path_factory, cams):
    """A tiny Panda dataset (half-size camera): 4 training and 2 validation pairs."""
    out = tmp_path_factory.mktemp("kt") / "panda"
    cfg = ds.GenConfig(robot="panda", splits={"train": 4, "val": 2}, seed=5)
    return ds.generate(load_spec("panda"), cfg, *cams, out, workers=1, progress=False).path


def _jobs(data, model_dir, **kw):
    cfg_kw = dict(
        coarse_width=8,
        refine_width=8,
        crop_px=64,
        hole=True,
        hole_rho_px=(4.0,),
        refine_scale=0.5,
        refine_head="regress",
    )
    tcfg = dt.TrainConfig(
        coarse_steps=3,
        refine_steps=2,
        batch_coarse=2,
        batch_refine=2,
        val_every=2,
        threads=1,
        fill_jitter=1.0,
    )
    jobs = []
    for cond, frac in (("markers", 0.5), ("clean", 1.0)):
        tc = tk.condition_train_config(tcfg, frac < 1, frac)
        jobs.append(
            kt.Job(
                "panda",
                cond,
                str(data),
                str(ds.image_dir(data, data, "panda", cond, "train")),
                str(model_dir / f"detector_panda_{cond}.pt"),
                cfg_kw,
                tc,
                fill_masks=True,
                **kw,
            )
        )
    return jobs


def _sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def test_checkpoints_do_not_depend_on_how_many_train_at_once(panda, tmp_path):
    sums = {}
    for workers in (1, 2):
        jobs = _jobs(panda, tmp_path / str(workers))
        res = kt.run_jobs(jobs, workers, progress=False)
        assert [(r["robot"], r["condition"]) for r in res] == [j.key for j in jobs]  # jobs' order
        assert [r["steps_done"] for r in res] == [r["steps_planned"] for r in res] == [3, 5]
        assert all(not r["reused"] and r["train_s"] > 0 for r in res)
        sums[workers] = [_sha(r["checkpoint"]) for r in res]
        det = dt.Detector.load(res[1]["checkpoint"], robot="panda")
        assert det.cfg.n_keypoints == len(ds.load_manifest(panda)["keypoint_names"])
        assert det.cfg.image_hw == (240, 320)
    assert sums[1] == sums[2]
    assert sums[1][0] != sums[1][1]  # the two conditions did train differently


def test_a_job_reads_no_test_image_and_keeps_its_callers_seal(panda, tmp_path):
    jobs = _jobs(panda, tmp_path)
    ds.seal("test")
    try:
        kt.run_jobs(jobs[:1], 1, progress=False)
        assert "test" in ds._SEALED  # the job's own seal did not lift the caller's
    finally:
        ds.unseal("test")
    kt.run_jobs(jobs[:1], 1, progress=False)
    assert "test" not in ds._SEALED


def test_reuse_loads_a_matching_checkpoint_and_refuses_another_training(panda, tmp_path):
    first = kt.run_jobs(_jobs(panda, tmp_path), 1, progress=False)
    again = kt.run_jobs(_jobs(panda, tmp_path, reuse=True), 1, progress=False)
    assert all(r["reused"] for r in again)
    assert [_sha(r["checkpoint"]) for r in again] == [_sha(r["checkpoint"]) for r in first]
    other = [
        kt.Job(**{**j.__dict__, "max_train_images": 3}) for j in _jobs(panda, tmp_path, reuse=True)
    ]
    with pytest.raises(par.TaskError, match="DetectorError: .*markers.pt was trained otherwise"):
        kt.run_jobs(other[:1], 1, progress=False)


def _fake_inpainted(src, root, method, splits=("train", "val")):
    """An inpainted dataset of ``src`` as notebook 03 lays it out: each split's marker images
    copied (standing in for fills of them, never read from a clean render), and a manifest
    listing their checksums."""
    out = Path(root) / "panda" / method
    files = {}
    for split in splits:
        d = out / split / "images"
        d.mkdir(parents=True)
        for f in sorted((Path(src) / split / "markers").glob("*.png")):
            shutil.copy2(f, d / f.name)
            files[f"{split}/images/{f.name}"] = _sha(d / f.name)
    (out / "manifest.json").write_text(json.dumps({"identity": {"method": method}, "files": files}))
    return out


def _audit_job(data, inpainted, model_dir, cond, val_own=True):
    job = _jobs(data, model_dir)[1]  # full steps, fill masks
    return kt.Job(
        **{
            **job.__dict__,
            "condition": cond,
            "images": str(ds.image_dir(data, inpainted, "panda", cond, "train")),
            "checkpoint": str(model_dir / f"detector_panda_{cond}.pt"),
            "val_images": str(ds.image_dir(data, inpainted, "panda", cond, "val"))
            if val_own
            else None,
        }
    )


def test_the_audit_finds_no_labelled_clean_read_in_learned_and_finds_clean_s(panda, tmp_path):
    inpainted = tmp_path / "inpainted"
    _fake_inpainted(panda, inpainted, "learned")
    reads = {}
    for cond in ("learned", "clean"):
        job = _audit_job(panda, inpainted, tmp_path / "m", cond)
        with ds.recording() as seen:  # workers=1: the job runs in this process
            (res,) = kt.run_jobs([job], 1, progress=False)
        reads[cond] = seen
        assert res["steps_done"] == res["steps_planned"] > 0 and res["n_read"] == len(seen)
        assert res["labelled_clean_reads"] == len(kt.labelled_clean_reads(seen, panda))
    assert reads["learned"] and not kt.labelled_clean_reads(reads["learned"], panda)
    assert not any("/clean/" in p for p in reads["learned"])
    assert any("/train/images/" in p for p in reads["learned"])
    # the same audit sees the clean condition's reads: of its training and validation splits
    hits = kt.labelled_clean_reads(reads["clean"], panda)
    assert {Path(p).parts[-3] for p in hits} == {"train", "val"}
    # validating on the paired clean renders (a job without its own val_images) is caught too
    job = _audit_job(panda, inpainted, tmp_path / "m2", "learned", val_own=False)
    (res,) = kt.run_jobs([job], 1, progress=False)
    assert res["labelled_clean_reads"] == 2  # the two validation renders
    # an unpaired split's clean images are allowed; a labelled split's are not
    assert kt.labelled_clean_reads([panda / "unpaired" / "clean" / "000000.png"], panda) == []
    assert kt.labelled_clean_reads([panda / "test_plain" / "clean" / "0.png"], panda)
