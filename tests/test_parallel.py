"""kpwork.parallel: one interface, three back ends (in process, local pool, Dask), same bytes."""

import logging
import os
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from kpwork import parallel as par

# Light imports only up here: the local pool's spawned processes import this module to find the
# task functions below.


# ---------------------------------------------------------------------- task functions
# Module level, so that workers can unpickle them: the local pool imports this module by name
# (spawn passes sys.path on), Dask workers get them by value (registered below).
def _square_late_first(x):
    time.sleep(0.05 if x < 2 else 0.0)  # the first items finish last
    return x * x


def _make_state(tag):
    return {
        "tag": tag,
        "token": uuid.uuid4().hex,
        "pid": os.getpid(),
        "thread": threading.get_ident(),
        "closed": False,
    }


def _use_state(state, x):
    return x, state["tag"], state["token"], state["pid"], state["thread"]


def _close_state(state):
    state["closed"] = True


def _states_held():
    return len(par._STATE)


def _fail_on_three(x):
    if x == 3:
        raise ValueError(f"no {x}s here")
    return x


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    # One worker process with two threads: the tasks cross a process boundary as on a cluster,
    # two run at once, and the fixture costs half the start-up of two worker processes
    # (measured on the 2-core machine under load: whole file 34 s against 51 s; 27 s with
    # processes=False, which would keep the tasks in this process).
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=2,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as c:
        yield c.scheduler_address
        par.close_client(c.scheduler_address)
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


@pytest.fixture(params=["in_process", "pool", "dask"])
def backend(request, monkeypatch):
    """map_ordered keyword arguments naming one back end."""
    monkeypatch.delenv(par.SCHEDULER_ENV, raising=False)
    if request.param == "dask":
        return {"scheduler": request.getfixturevalue("cluster")}
    return {"workers": 1 if request.param == "in_process" else 2}


# ---------------------------------------------------------------------- the interface
def test_results_come_in_input_order(backend):
    assert par.map_ordered(_square_late_first, range(8), **backend) == [x * x for x in range(8)]


def test_state_is_built_once_per_worker_and_handed_to_every_item(backend):
    out = par.map_ordered(
        _use_state, range(12), init=_make_state, initargs=("t",), chunksize=2, **backend
    )
    assert [o[0] for o in out] == list(range(12))
    assert {o[1] for o in out} == {"t"}
    workers = {(pid, thread) for *_, pid, thread in out}
    tokens = {o[2] for o in out}
    assert len(tokens) == len(workers) < 6  # one state per worker, not one per chunk
    if "scheduler" in backend:  # released on the workers when the map ends
        assert set(par.client(backend["scheduler"]).run(_states_held).values()) == {0}


def test_in_process_state_is_torn_down():
    seen = []

    def fn(state, x):
        seen.append(state)
        return x

    assert par.map_ordered(
        fn, [1, 2], init=_make_state, initargs=("t",), teardown=_close_state, scheduler=""
    ) == [1, 2]
    assert seen[0] is seen[1] and seen[0]["closed"] and seen[0]["pid"] == os.getpid()


def test_an_error_names_the_item_and_propagates(backend):
    with pytest.raises(
        par.TaskError,
        match=r"_fail_on_three failed on item 3 \(3\): "
        r"ValueError: no 3s here",
    ) as e:
        par.map_ordered(_fail_on_three, range(8), chunksize=2, **backend)
    assert e.value.index == 3


def test_a_worker_on_another_checkout_refuses_the_task():
    task = par._Task(abs, None, (), None, "k", digest="0" * 64)
    with pytest.raises(RuntimeError, match="install the same commit and library versions"):
        par._run_chunk(task, 0, [1])
    ok = par._Task(abs, None, (), None, "k", digest=par.environment_digest())
    assert par._run_chunk(ok, 0, [-1, -2]) == [1, 2]


def test_scheduler_comes_from_the_argument_else_the_environment(monkeypatch):
    monkeypatch.setenv(par.SCHEDULER_ENV, "tcp://somewhere:8786")
    assert par.scheduler_address() == "tcp://somewhere:8786"
    assert par.scheduler_address("tcp://other:1") == "tcp://other:1"
    assert par.scheduler_address("") is None  # forced local
    assert "dask cluster at tcp://somewhere:8786" == par.describe(2)
    monkeypatch.delenv(par.SCHEDULER_ENV)
    assert par.scheduler_address() is None and par.describe(2) == "local pool of 2 processes"


def test_bad_arguments_and_an_unreachable_scheduler_are_named(monkeypatch):
    with pytest.raises(ValueError, match="chunksize must be >= 1"):
        par.map_ordered(abs, [1], chunksize=0)
    with pytest.raises(ValueError, match="teardown needs an init"):
        par.map_ordered(abs, [1], teardown=_close_state)
    monkeypatch.setattr(par, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(RuntimeError, match=r"cannot reach the Dask scheduler tcp://127\.0\.0\.1:9"):
        par.map_ordered(abs, [1], scheduler="tcp://127.0.0.1:9")


# ---------------------------------------------------------------------- real workloads
def _tasks_run_by(address):
    """Context manager recording the tasks the cluster runs inside it (``.data``)."""
    import distributed

    return distributed.get_task_stream(client=par.client(address))


def _ran(stream, fn_name: str) -> int:
    return sum(fn_name in str(t["key"]) for t in stream.data)


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under root, by relative path (timing.json: wall clock, kept out of the
    manifest for that reason)."""
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != "timing.json"
    }


def test_notebook_02_pairs_and_03_fills_are_the_same_bytes_on_a_dask_cluster(
    cluster, cams, tmp_path, monkeypatch
):
    """02's renders in a local pool of two, 03's TELEA fills in process (the smoke profile's
    way), then both on the cluster."""
    import cv2
    import torch

    from kpwork import datasets as ds
    from kpwork.robots import load_spec
    from kpwork.stages import inpainting as st

    cfg = ds.GenConfig(robot="panda", splits={"train": 3}, seed=5)
    threads = torch.get_num_threads(), cv2.getNumThreads()  # an in-process worker sets both

    def make(where):
        g = ds.generate(
            load_spec("panda"),
            cfg,
            *cams,
            tmp_path / where / "panda",
            workers=2,
            progress=False,
            chunk=1,
        )  # three tasks: both workers render
        try:
            st.inpaint_dataset(
                g.path, tmp_path / where / "telea", "telea", workers=1, progress=False
            )
        finally:
            torch.set_num_threads(threads[0])
            cv2.setNumThreads(threads[1])
        return g.path.parent

    monkeypatch.delenv(par.SCHEDULER_ENV, raising=False)
    made = {"local": make("local")}
    monkeypatch.setenv(par.SCHEDULER_ENV, cluster)
    with _tasks_run_by(cluster) as ran:
        made["dask"] = make("dask")
    assert _ran(ran, "datasets.image._run_pair") == 3
    assert _ran(ran, "inpainting.fills._run_item") == 1
    local, dask = _tree(made["local"] / "panda"), _tree(made["dask"] / "panda")
    assert len([f for f in local if f.startswith("train/markers/")]) == 3
    assert local == dask
    local, dask = _tree(made["local"] / "telea"), _tree(made["dask"] / "telea")
    assert len([f for f in local if f.startswith("train/images/")]) == 3
    local.pop("manifest.json"), dask.pop("manifest.json")  # holds the source path and wall_s
    assert local == dask


def test_notebook_02s_speed_figure_is_measured_here_even_with_a_cluster_named(cams, monkeypatch):
    from kpwork import datasets as ds
    from kpwork.robots import load_spec

    monkeypatch.setenv(par.SCHEDULER_ENV, "tcp://127.0.0.1:9")  # nothing listens there
    cfg = ds.GenConfig(robot="panda", splits={"train": 1}, seed=5)
    t = ds.benchmark(load_spec("panda"), cfg, *cams, n_pairs=1, workers=1)
    assert t["pairs"] == 1 and t["wall_s"] > 0


def _flip_monte_carlo_serial(
    S, which, kind, methods, trials, noise_px, range_m, lateral_frac, yaw_jitter_deg, rng
):
    """stages.solvepnp_failure.flip_monte_carlo as it was at 08cdf59 (one estimate_views per
    trial, its noise drawn between the solves): the figures notebook 06 made before the batch."""
    import pandas as pd

    from kpwork import docking as dk

    tg = S.target(which)
    poses = dk.random_base_poses(trials, range_m, lateral_frac, yaw_jitter_deg, rng)
    sigmas = rng.uniform(*noise_px, size=trials)
    views = dk.projected_views(
        tg, S.camera, S.T_base_cam, [(f"mc{i}", T) for i, T in enumerate(poses)], kind
    )
    parts = []
    for i, (v, sigma) in enumerate(zip(views, sigmas, strict=True)):
        df = dk.estimate_views([v], methods, S.camera, tg, S.T_base_cam, float(sigma), 1, rng)
        df["trial"] = i
        df["noise_px"] = sigma
        parts.append(df)
    out = pd.concat(parts, ignore_index=True)
    out["target"] = which
    out["points"] = kind
    return out


def test_notebook_06_monte_carlo_is_the_same_bytes_before_the_batch_and_on_dask(
    cluster, monkeypatch
):
    import numpy as np
    import pandas as pd

    from kpwork import params
    from kpwork.stages import solvepnp_failure as study

    monkeypatch.delenv(par.SCHEDULER_ENV, raising=False)
    S = study.setup(params.load("06_solvepnp_failure", profile="smoke"))
    args = (S, "raised", "box", ["iterative", "recommended"], 150, (1.0, 4.0), (0.4, 1.6), 0.4, 5.0)
    ref = _flip_monte_carlo_serial(*args, np.random.default_rng(7))
    runs = {"in process": study.flip_monte_carlo(*args, np.random.default_rng(7))}
    monkeypatch.setenv(par.SCHEDULER_ENV, cluster)
    with _tasks_run_by(cluster) as ran:
        runs["dask"] = study.flip_monte_carlo(*args, np.random.default_rng(7))
    assert _ran(ran, "docking.trials._solve_one") == 3  # 150 trials, 64 a task
    assert len(ref) == 300 and ref.flipped.any()  # a study with something to show
    for name, df in runs.items():
        # every float written to its last bit (17 significant digits round-trip a double)
        assert df.to_csv(float_format="%.17g") == ref.to_csv(float_format="%.17g"), name
        pd.testing.assert_frame_equal(df, ref, check_exact=True)
