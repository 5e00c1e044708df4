"""Notebook 07's latency-aware excavator PID on a draw of moves of its own, outside the
held-out draw (docs/findings/control.md).

A rule of the latency-aware variant is chosen on draws like this one, never on the notebook's
held-out moves (stream ``[seed, 20]``). The setup is the notebook's: the default profile's
detector, camera noise, error model (its own stills, seed + 2) and motor; the moves come from
stream ``[seed, --stream]``. ``--set`` overrides params of notebook 07 (JSON), e.g.
``--set '{"la_dead_reckon": false}'``. Prints one row per move and the success rate; writes
them to ``--out``.

    .venv/bin/python experiments/pid_draw.py --stream 77 --moves 20
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from kpwork import control_sim as cs
from kpwork import params
from kpwork.stages import control_simulation as study

STEM = "07_control_simulation"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="default")
    ap.add_argument("--stream", type=int, default=77, help="not 20: that is the held-out draw")
    ap.add_argument("--moves", type=int, default=20)
    ap.add_argument("--set", default="{}", help="JSON of notebook 07 params to override")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="/tmp/kpwork_pid_draw")
    a = ap.parse_args()
    if a.stream == 20:
        raise SystemExit("stream 20 is notebook 07's held-out draw: choose another")
    values = params.read_yaml(params.params_path(STEM, a.profile))
    values.update(json.loads(a.set))
    P = params.validate(STEM, values, source=f"params/{a.profile} with --set")
    S = study.setup(P)
    per = cs.Perception(
        P.detector_excavator_path,
        P.pid_noise_px,
        P.pid_min_score,
        np.random.default_rng(P.seed + 11),
        P.detector_passes,
        P.camera_noise_dn,
    )
    err_model = study.fit_error_model(
        S,
        per,
        P.pid_error_model_frames,
        P.pid_offset_rad,
        P.margin_px,
        np.random.default_rng(P.seed + 2),
    )
    pairs = study.valid_pairs(
        S,
        "excavator",
        a.moves,
        P.pid_offset_rad,
        P.margin_px,
        np.random.default_rng([P.seed, a.stream]),
    )
    readings = {k: v for k, v in study.pid_readings(P).items() if "latency" in k}
    t0 = time.perf_counter()
    df, _, _ = study.pid_study(
        S, pairs, per, readings, P.render_frames, err_model, stream=a.stream, workers=a.workers
    )
    pd.set_option("display.width", 250)
    pd.set_option("display.max_columns", 30)
    cols = [
        "target",
        "err_gt_deg_j3",
        "err_gt_deg_j4",
        "ee_err_cm",
        "tail_swing_deg",
        "time_to_steady_s",
        "blind_stop_s",
        "success",
    ]
    print(df[cols].round(2).to_string(index=False))
    summary = {
        "stream": a.stream,
        "moves": a.moves,
        "set": json.loads(a.set),
        "success_rate": float(df.success.mean()),
        "ee_err_cm_mean": float(df.ee_err_cm.mean()),
        "seconds": time.perf_counter() - t0,
    }
    print(json.dumps(summary))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / f"moves_{a.stream}.csv", index=False)
    (out / f"summary_{a.stream}.json").write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
