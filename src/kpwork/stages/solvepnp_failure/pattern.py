"""Section 7 of notebook 06: seed 004's whole Fig. 2 pattern, its six items measured on simulated
estimates under every set of candidate causes over a sweep of the location coordinates."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pandas as pd

from ... import docking as dk
from ... import geometry as geo
from .studies import FIG2_METHODS, Setup

# ---------------------------------------------------------------------- seed 004's whole pattern
#: the items of seed 004 §4 / Fig. 2, each measured by :func:`fig2_item_stats`
FIG2_ITEMS = (
    "abs_x_grows",
    "left_not_mirror",
    "x_negative",
    "range_under",
    "left_far_near_amcl",
    "iterative_flips_most",
)
FIG2_ITEM_TEXT = {
    "abs_x_grows": "estimated |x| grows with true |x| (left_far aside)",
    "left_not_mirror": "left half not a mirror of the right",
    "x_negative": "all non-ITERATIVE estimates at x < 0",
    "range_under": "distance underestimated at every location",
    "left_far_near_amcl": "left_far lands near amcl",
    "iterative_flips_most": "ITERATIVE flips almost all estimates",
}
#: candidate causes: the 512x512 detector input with its boxes mapped back per axis (rounding
#: only), with the width's factor for both axes, with the height's factor for both axes, or not
#: at all (four levels of one cause, exclusive); ground truth noted at the robot's base; heading
#: offsets at the six locations; the object points measured in a left-handed frame (the raised
#: logo's offset towards the camera entered as +z, a mirror image of the target); the boxes
#: handed over in the detector's order of confidence (one order per location: its fifteen
#: images of a static scene rank the logos alike)
FIG2_CAUSES = (
    "resize_per_axis",
    "resize_width_factor",
    "resize_height_factor",
    "resize_unmapped",
    "base_truth",
    "heading",
    "mirrored_model",
    "confidence_order",
)
_RESIZE = ("resize_per_axis", "resize_width_factor", "resize_height_factor", "resize_unmapped")
# the thresholds an item's statistic is judged by (see fig2_item_stats)
FIG2_GROWTH_MIN_RHO = 0.6
FIG2_MIRROR_MIN_ASYM = 0.5
FIG2_NEGATIVE_MIN_SHARE = 0.95
FIG2_NEAR_MAX_RATIO = 0.5
FIG2_FLIP_MIN_SHARE = 0.8


def fig2_cause_sets() -> list[tuple[str, ...]]:
    """Every set of causes (at most one resize level), the empty set first, by size."""
    out = []
    for k in range(len(FIG2_CAUSES) + 1):
        for c in itertools.combinations(FIG2_CAUSES, k):
            if sum(x in _RESIZE for x in c) <= 1:
                out.append(c)
    return out


def cause_set_name(causes) -> str:
    return " + ".join(causes) if causes else "none"


def fig2_clusters(df: pd.DataFrame, exclude=("iterative",)) -> pd.DataFrame:
    """Per location (seed 004's order): the median estimate (x, y, range) and the median
    truth (x_true, range_true) over the solved rows of the methods not in ``exclude``."""
    keep = ~df.failed.to_numpy(bool) & ~df.method.isin(list(exclude)).to_numpy()
    loc = df.location.to_numpy()[keep]
    cols = ["x_m", "y_m", "range_m", "x_true_m", "range_true_m"]
    vals = df[cols].to_numpy(float)[keep]
    out = []
    for name in dk.LOCATIONS:
        m = loc == name
        if not m.any():
            raise ValueError(f"no solved estimate at {name}")
        out.append(np.median(vals[m], axis=0))
    return pd.DataFrame(out, index=list(dk.LOCATIONS), columns=cols)


def _spearman(a, b) -> float:
    ra, rb = pd.Series(a).rank().to_numpy(), pd.Series(b).rank().to_numpy()
    if ra.std() == 0 or rb.std() == 0:
        return 0.0
    return float(np.corrcoef(ra, rb)[0, 1])


def fig2_item_stats(df: pd.DataFrame) -> dict[str, float]:
    """The statistic each item of seed 004's pattern is judged by, from one estimate set (rows
    as :func:`kpwork.docking.estimate_views` gives them; x and range in the frame seed 004
    reads, truth columns as noted):

    * ``abs_x_grows``: Spearman correlation of |x| with |x_true| over the cluster medians of
      the five locations other than ``left_far`` (seed 004 sets it apart);
    * ``left_not_mirror``: for the pairs (left_close, right_close) and (left_far, right_far),
      with ``a`` the mid-point of their true x (the axis their truths mirror about),
      ``|x_L + x_R - 2a| / (|x_L - a| + |x_R - a|)``, averaged: 0 for mirrored estimates, 1
      for both on one side of ``a``;
    * ``x_negative``: the share of non-ITERATIVE solves with x < 0;
    * ``range_under``: the share of locations whose median range error is negative (the
      mean range error is ``range_err_mean_m``);
    * ``left_far_near_amcl``: the distance between the ``left_far`` and ``amcl`` cluster
      medians (x, y, range) over the median distance between all pairs of the six, and
      ``left_far_nearest_is_amcl`` (1 or 0);
    * ``iterative_flips_most``: ITERATIVE's flip share among its solves.
    """
    c = fig2_clusters(df)
    five = c.drop(index="left_far")
    out = {"abs_x_grows": _spearman(five.x_true_m.abs(), five.x_m.abs())}
    asym = []
    for side in ("close", "far"):
        L, R = c.loc[f"left_{side}"], c.loc[f"right_{side}"]
        a = (L.x_true_m + R.x_true_m) / 2
        den = abs(L.x_m - a) + abs(R.x_m - a)
        asym.append(abs(L.x_m + R.x_m - 2 * a) / den if den > 0 else 0.0)
    out["left_not_mirror"] = float(np.mean(asym))
    ok = df[~df.failed & (df.method != "iterative")]
    out["x_negative"] = float((ok.x_m < 0).mean())
    err = c.range_m - c.range_true_m
    out["range_under"] = float((err < 0).mean())
    out["range_err_mean_m"] = float((ok.range_m - ok.range_true_m).mean())
    # not an item: whether y stays the small offset seed 004 saw ("accurate for estimating the
    # small offset in y"), the median over locations of the cluster's |y|
    out["y_abs_median_m"] = float(np.median(np.abs(c.y_m)))
    xyz = c[["x_m", "y_m", "range_m"]].to_numpy()
    d = np.linalg.norm(xyz[:, None] - xyz[None], axis=-1)
    iu = np.triu_indices(len(xyz), 1)
    i_lf, i_amcl = dk.LOCATIONS.index("left_far"), dk.LOCATIONS.index("amcl")
    scale = float(np.median(d[iu]))
    out["left_far_near_amcl"] = float(d[i_lf, i_amcl] / scale) if scale > 0 else np.inf
    others = [j for j in range(len(xyz)) if j != i_lf]
    out["left_far_nearest_is_amcl"] = float(others[int(np.argmin(d[i_lf, others]))] == i_amcl)
    it = df[(df.method == "iterative") & ~df.failed]
    out["iterative_flips_most"] = float(it.flipped.mean()) if len(it) else np.nan
    return out


def fig2_items(stats: dict[str, float]) -> dict[str, bool]:
    """Whether each item holds, from :func:`fig2_item_stats`' statistics."""
    return {
        "abs_x_grows": stats["abs_x_grows"] >= FIG2_GROWTH_MIN_RHO,
        "left_not_mirror": stats["left_not_mirror"] > FIG2_MIRROR_MIN_ASYM,
        "x_negative": stats["x_negative"] >= FIG2_NEGATIVE_MIN_SHARE,
        "range_under": stats["range_under"] == 1.0,
        "left_far_near_amcl": bool(stats["left_far_nearest_is_amcl"])
        and stats["left_far_near_amcl"] < FIG2_NEAR_MAX_RATIO,
        "iterative_flips_most": bool(stats["iterative_flips_most"] >= FIG2_FLIP_MIN_SHARE),
    }


def detector_boxes(
    uv: np.ndarray, resize: str | None, width: int, height: int, input_px: int = 512
) -> np.ndarray:
    """Box corners (N, 2) in 960x720 pixels as a detector run on a ``input_px`` square input
    would hand them over. ``resize``: None, the full-resolution corners unchanged;
    ``"resize_per_axis"`` rounded to the input's whole pixels and mapped back with each axis's
    factor (width / input, height / input); ``"resize_width_factor"`` mapped back with the
    width's factor for both axes (v stretched by width / height); ``"resize_height_factor"``
    with the height's factor for both axes (u shrunk by height / width towards u = 0);
    ``"resize_unmapped"`` left in the input's pixels."""
    uv = np.asarray(uv, dtype=float)
    if resize is None:
        return uv.copy()
    sx, sy = width / input_px, height / input_px
    q = np.round(uv / [sx, sy])  # the detector's box, in the input's pixels
    if resize == "resize_per_axis":
        return q * [sx, sy]
    if resize == "resize_width_factor":
        return q * sx
    if resize == "resize_height_factor":
        return q * sy
    if resize == "resize_unmapped":
        return q
    raise ValueError(f"unknown resize {resize!r}; choose one of {_RESIZE} or None")


def base_truth(df: pd.DataFrame, views: list[dk.View], offset_m: float) -> pd.DataFrame:
    """``df`` with x_true_m and range_true_m of the robot's base instead of its camera: the
    point ``offset_m`` behind the camera along its horizontal viewing direction (board frame:
    y is vertical). Rows are matched to views by (location, draw) in ``views``' order."""
    out = df.copy()
    truth = {}
    for i, v in enumerate(views):
        T = geo.inverse(v.T_cam_board)
        f = T[:3, 2].copy()
        f[1] = 0.0
        b = T[:3, 3] - offset_m * f / np.linalg.norm(f)
        truth[i] = (b[0], -b[2])
    idx = out["view"].to_numpy()
    out["x_true_m"] = [truth[i][0] for i in idx]
    out["range_true_m"] = [truth[i][1] for i in idx]
    return out


def fig2_views(
    S: Setup,
    lateral_m,
    range_m,
    yaw_offset_deg,
    images: int,
    jitter_m: float,
    jitter_deg: float,
    rng: np.random.Generator,
) -> list[dk.View]:
    """``images`` views per location (box corners of projected outlines: a perfect
    detector), the base jittered as :func:`kpwork.docking.render_shots` does."""
    poses = []
    for loc in dk.locations(lateral_m, range_m, yaw_offset_deg):
        for _ in range(images):
            dx, dy = rng.normal(scale=jitter_m, size=2)
            dyaw = np.radians(rng.normal(scale=jitter_deg))
            poses.append(
                (
                    loc.name,
                    dk.T_world_base(loc.lateral_m + dx, loc.range_m + dy, loc.yaw_rad + dyaw),
                )
            )
    return dk.projected_views(S.raised, S.camera, S.T_base_cam, poses, "box")


def boxes_in_view(S: Setup, views: list[dk.View], margin_px: float = 2.0) -> bool:
    """Whether every box corner of every view lies inside the image."""
    uv = np.concatenate([v.uv for v in views])
    w, h = S.camera.width, S.camera.height
    return bool(np.all((uv >= margin_px) & (uv <= [w - margin_px, h - margin_px])))


def mirrored_views(views: list[dk.View]) -> list[dk.View]:
    """``views`` with the object points the solver is given mirrored in z (board frame): the
    target measured in a left-handed frame (x right, y down as in Fig. 1, the raise towards
    the camera counted positive), so the raised logo stands behind the board in the model. The
    image points and the truth are unchanged; coplanar points are their own mirror image."""
    M = np.diag([1.0, 1.0, -1.0])
    return [dataclasses.replace(v, P_obj=v.P_obj @ M) for v in views]


def fig2_estimates(
    S: Setup,
    views: list[dk.View],
    resize: str | None,
    noise_px: float,
    rng: np.random.Generator,
    input_px: int = 512,
    workers: int = 1,
    mirrored: bool = False,
    order: dict[str, np.ndarray] | None = None,
) -> pd.DataFrame:
    """Seed 004's pipeline on ``views``: detector noise on the box corners, the boxes handed
    over as ``resize`` says (:func:`detector_boxes`), ITERATIVE, P3P and EPnP on the object
    points (mirrored in z when ``mirrored``: :func:`mirrored_views`), ``tvec`` read; ``order``
    (location -> a permutation of the three logos) hands each location's boxes over in that
    order against the fixed order of the object points. One row per view and method, with
    ``view`` the view's index; a solve is flipped when it puts the centroid of the object
    points it was given behind the camera."""
    w, h = S.camera.width, S.camera.height
    solve_views = mirrored_views(views) if mirrored else views
    drawn = []
    for i, (v, sv) in enumerate(zip(views, solve_views, strict=True)):
        uv = detector_boxes(dk.noisy_uv(v, noise_px, rng), resize, w, h, input_px)
        if order is not None:
            uv = uv.reshape(3, -1, 2)[order[v.location]].reshape(-1, 2)
        drawn.append((sv, i, uv))
    rows = dk.solve_drawn(
        drawn, FIG2_METHODS, S.camera, S.raised, S.T_base_cam, "tvec", workers=workers
    )
    df = pd.DataFrame([r for rs in rows for r in rs])
    return df.rename(columns={"draw": "view"})


#: the location coordinates seed 004 §4 / Fig. 2 allow, as read there (m): lateral x (left
#: negative) and range of each location; the board must be in view at every one
FIG2_ALLOWED = {
    "dock": ((-0.05, 0.05), (0.3, 0.6)),
    "amcl": ((-0.2, 0.2), (1.0, 2.0)),
    "left_close": ((-0.4, -0.1), (0.5, 1.0)),
    "left_far": ((-0.7, -0.2), (1.0, 2.0)),
    "right_close": ((0.1, 0.4), (0.5, 1.0)),
    "right_far": ((0.2, 0.7), (1.0, 2.0)),
}


def sample_locations(rng: np.random.Generator, heading_max_deg: float):
    """One draw of the six locations within :data:`FIG2_ALLOWED` (uniform; a far location
    farther from the board centre than its side's close one), with heading offsets uniform in
    +-``heading_max_deg``: (lateral, range, yaw offsets)."""
    while True:
        lat, rng_ = [], []
        for loc in dk.LOCATIONS:
            (x0, x1), (r0, r1) = FIG2_ALLOWED[loc]
            lat.append(rng.uniform(x0, x1))
            rng_.append(rng.uniform(r0, r1))
        d = np.hypot(lat, rng_)
        if d[3] > d[2] and d[5] > d[4]:
            return lat, rng_, list(rng.uniform(-heading_max_deg, heading_max_deg, size=6))


def fig2_sweep(
    S: Setup,
    samples: int,
    images: int,
    noise_px: float,
    jitter_m: float,
    jitter_deg: float,
    base_offset_m: float,
    heading_max_deg: float,
    rng: np.random.Generator,
    first=None,
    input_px: int = 512,
    workers: int = 1,
) -> pd.DataFrame:
    """Every cause set of :func:`fig2_cause_sets` on ``samples`` draws of the locations
    (:func:`sample_locations`; ``first`` = (lateral, range) replaces the first draw's
    coordinates, e.g. the notebook's own). Within a draw every set sees the same poses, and
    the sets with heading offsets the same offsets. One row per draw and set: each item's
    statistic and whether it holds (``ok_<item>``)."""
    rows = []
    for k in range(samples):
        for _ in range(100):
            lat, rng_, yaw = sample_locations(rng, heading_max_deg)
            if first is not None and k == 0:
                lat, rng_ = list(first[0]), list(first[1])
            vs = {
                hd: fig2_views(
                    S,
                    lat,
                    rng_,
                    yaw if hd else [0.0] * 6,
                    images,
                    jitter_m,
                    jitter_deg,
                    np.random.default_rng(rng.integers(2**32)),
                )
                for hd in (False, True)
            }
            if all(boxes_in_view(S, v) for v in vs.values()):
                break
        else:
            raise RuntimeError("no draw of the locations keeps the board in view")
        # one confidence order of the three logos per location, the same for every set
        perm = {loc: rng.permutation(3) for loc in dk.LOCATIONS}
        est = {}
        for resize in (None, *_RESIZE):
            sub = np.random.default_rng(rng.integers(2**32))
            for hd in (False, True):
                seed = sub.integers(2**32)
                for mirrored, ordered in itertools.product((False, True), repeat=2):
                    # the same noise for every set of a draw: only the causes differ
                    est[resize, hd, mirrored, ordered] = fig2_estimates(
                        S,
                        vs[hd],
                        resize,
                        noise_px,
                        np.random.default_rng(seed),
                        input_px,
                        workers,
                        mirrored,
                        perm if ordered else None,
                    )
        for causes in fig2_cause_sets():
            resize = next((c for c in causes if c in _RESIZE), None)
            hd = "heading" in causes
            df = est[resize, hd, "mirrored_model" in causes, "confidence_order" in causes]
            if "base_truth" in causes:
                df = base_truth(df, vs[hd], base_offset_m)
            st = fig2_item_stats(df)
            ok = fig2_items(st)
            row = dict(
                draw=k,
                causes=cause_set_name(causes),
                n_causes=len(causes),
                **{c: c in causes for c in FIG2_CAUSES},
                **st,
            )
            row.update({f"ok_{i}": bool(v) for i, v in ok.items()})
            rows.append(row)
    return pd.DataFrame(rows)


def fig2_verdict(sweep: pd.DataFrame, min_rate: float = 0.5) -> tuple[pd.DataFrame, str]:
    """Per cause set: each item's reproduction rate over the draws, ``items_reproduced`` (the
    items whose rate is at least ``min_rate``); and the best set's name: the most items
    reproduced, then the fewest causes, then the highest mean rate."""
    t = sweep.groupby("causes", sort=False).agg(
        n_causes=("n_causes", "first"), **{i: (f"ok_{i}", "mean") for i in FIG2_ITEMS}
    )
    t["items_reproduced"] = (t[list(FIG2_ITEMS)] >= min_rate).sum(axis=1)
    t["mean_rate"] = t[list(FIG2_ITEMS)].mean(axis=1)
    best = t.sort_values(
        ["items_reproduced", "n_causes", "mean_rate"], ascending=[False, True, False], kind="stable"
    ).index[0]
    return t.reset_index(), best
