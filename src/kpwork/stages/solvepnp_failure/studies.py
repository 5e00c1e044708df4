"""Sections 1-6 of notebook 06: the setup, seed 004's Fig. 2 reproduced, one table per candidate
cause (coplanarity, twins, conditioning, intrinsics and ordering) and the Monte Carlo checks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ... import docking as dk
from ... import geometry as geo
from ... import pnp
from ...camera import Camera
from ...params import Params, ParamsError

FIG2_METHODS = ["iterative", "p3p", "epnp"]  # seed 004's three flags


@dataclass
class Setup:
    """Everything the studies share: the true camera, both targets, the mount, the places."""

    camera: Camera
    raised: dk.Target
    coplanar: dk.Target
    T_base_cam: np.ndarray
    locations: list[dk.Location]

    def target(self, which: str) -> dk.Target:
        if which not in ("raised", "coplanar"):
            raise ValueError(f"target must be 'raised' or 'coplanar', got {which!r}")
        return self.raised if which == "raised" else self.coplanar

    def location_poses(self) -> list[tuple[str, np.ndarray]]:
        return [
            (loc.name, dk.T_world_base(loc.lateral_m, loc.range_m, loc.yaw_rad))
            for loc in self.locations
        ]


def setup(P: Params) -> Setup:
    """Build the scene objects from the stage parameters; cross-key checks raise ParamsError."""
    if P.mc_noise_min_px > P.mc_noise_max_px:
        raise ParamsError(
            f"mc_noise_min_px = {P.mc_noise_min_px} must not exceed "
            f"mc_noise_max_px = {P.mc_noise_max_px}"
        )
    if P.mc_range_min_m >= P.mc_range_max_m:
        raise ParamsError(
            f"mc_range_min_m = {P.mc_range_min_m} must be below mc_range_max_m = {P.mc_range_max_m}"
        )
    if P.mc_noise_min_px <= 0:
        raise ParamsError(
            f"mc_noise_min_px = {P.mc_noise_min_px} must be > 0 (the Cramer-Rao bound needs noise)"
        )
    cam = dk.c920(
        P.fx_px,
        P.fy_px,
        P.cx_px,
        P.cy_px,
        (P.k1, P.k2, P.p1, P.p2, P.k3),
        P.image_width_px,
        P.image_height_px,
    )
    w, h = P.board_w_m, P.board_h_m
    lw, lh = P.logo_w_m, P.logo_h_m
    if 2 * lw > w or 2 * lh > h:
        raise ParamsError(f"two logos of {lw} x {lh} m do not fit the {w} x {h} m board")
    # seed 004 Fig. 1: two logos side by side along the top, one centred below
    gap_x, gap_y = (w - 2 * lw) / 3, (h - 2 * lh) / 3
    xy = ((gap_x, gap_y), (2 * gap_x + lw, gap_y), ((w - lw) / 2, 2 * gap_y + lh))
    raised = dk.Target(
        w, h, lw, lh, xy, P.raised_logo, P.raise_m if P.raised_logo >= 0 else 0.0, P.board_top_m
    )
    locs = dk.locations(list(P.loc_lateral_m), list(P.loc_range_m), list(P.loc_yaw_offset_deg))
    return Setup(
        cam, raised, raised.coplanar(), dk.T_base_cam(P.cam_height_m, P.cam_pitch_deg), locs
    )


def table(parts: dict[str, pd.DataFrame], by: list[str] | None = None) -> pd.DataFrame:
    """One summary table from labelled trial frames: a ``case`` column, then the errors."""
    out = []
    for label, df in parts.items():
        s = dk.summarize(df, by or ["method"])
        s.insert(0, "case", label)
        out.append(s)
    return pd.concat(out, ignore_index=True)


# ---------------------------------------------------------------------- seed 004 Fig. 2
def repro_metrics(df: pd.DataFrame) -> dict[str, float]:
    """``repro_lateral_err_cm_paper_setup_<location>``: the median absolute lateral error (cm)
    of seed 004's reading over the images at a location, averaged over its three methods (the
    median, because a single divergent solve can be metres off and would stand for the whole
    cluster); their mean; the worst single error; and ``repro_flip_rate_iterative``, the
    fraction of ITERATIVE poses point-reflected."""
    out = {}
    for loc in dk.LOCATIONS:
        g = df[(df.location == loc) & ~df.failed]
        per_method = g.groupby("method")["lateral_err_m"].apply(lambda s: s.abs().median())
        out[f"repro_lateral_err_cm_paper_setup_{loc}"] = 100 * float(per_method.mean())
    out["repro_lateral_err_cm_paper_setup_mean"] = float(np.mean(list(out.values())))
    out["repro_lateral_err_cm_paper_setup_worst"] = 100 * float(
        df.loc[~df.failed, "lateral_err_m"].abs().max()
    )
    it = df[(df.method == "iterative") & ~df.failed]
    out["repro_flip_rate_iterative"] = float(it["flipped"].mean())
    return out


def plot_fig2(df: pd.DataFrame, title: str = ""):
    """3D scatter of read positions (cm) per method, ground truth black (seed 004 Fig. 2).

    Axes: x lateral, z range (depth of the plot), y vertical (down), as seed 004 plots them.
    """
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(9, 7))
    ax = fig.add_subplot(projection="3d")
    markers = dict(zip(dk.LOCATIONS, "o^svDP", strict=True))
    colours = dict(zip(df.method.unique(), plt.cm.tab10.colors, strict=False))
    ok = df[~df.failed]
    for (m, loc), g in ok.groupby(["method", "location"], sort=False):
        ax.scatter(
            100 * g.x_m,
            100 * g.range_m,
            100 * g.y_m,
            color=colours[m],
            marker=markers[loc],
            s=14,
            alpha=0.7,
            label=m if loc == dk.LOCATIONS[0] else None,
        )
    gt = ok.groupby("location", sort=False)[["x_true_m", "y_true_m", "range_true_m"]].mean()
    for loc, r in gt.iterrows():
        ax.scatter(
            100 * r.x_true_m,
            100 * r.range_true_m,
            100 * r.y_true_m,
            color="k",
            marker=markers[loc],
            s=60,
            label=f"truth {loc}",
        )
    ax.scatter(0, 0, 0, color="grey", marker="x", s=40)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("z: range (cm)")
    ax.set_zlabel("y (cm, down)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    return fig


# ---------------------------------------------------------------------- coplanarity
def coplanarity_study(
    S: Setup,
    raises_m: list[float],
    kinds: list[str],
    methods: list[str],
    noise_px: float,
    draws: int,
    rng: np.random.Generator,
    workers: int = 1,
) -> pd.DataFrame:
    """Flip rate and errors against the raise of one logo, with the initialisation OpenCV's
    ITERATIVE picks for those object points (projected points at the six locations).
    ``workers``: see :func:`kpwork.docking.estimate_views` (the rows do not depend on it)."""
    parts = []
    for h in raises_m:
        base = S.raised if S.raised.raised >= 0 else dk.Target(raised=1)
        tg = dk.Target(
            base.board_w_m,
            base.board_h_m,
            base.logo_w_m,
            base.logo_h_m,
            base.logo_xy_m,
            base.raised if h > 0 else -1,
            h,
            base.board_top_m,
        )
        for kind in kinds:
            views = dk.projected_views(tg, S.camera, S.T_base_cam, S.location_poses(), kind)
            df = dk.estimate_views(
                views, methods, S.camera, tg, S.T_base_cam, noise_px, draws, rng, workers=workers
            )
            s = dk.summarize(df, ["method"])
            init, ratio = pnp.opencv_iterative_init(views[0].P_obj)
            s.insert(0, "iterative_init", init)
            s.insert(0, "eig_ratio", ratio)
            s.insert(0, "points", kind)
            s.insert(0, "raise_cm", 100 * h)
            parts.append(s)
    return pd.concat(parts, ignore_index=True)


# ---------------------------------------------------------------------- cheirality / twins
def twin_table(S: Setup, kinds: list[str]) -> pd.DataFrame:
    """Reprojection error (px) of the point-reflected twin of the true pose, noise-free, per
    target and point kind: 0 means OpenCV's cost cannot tell the twin from the truth."""
    rows = []
    for which in ("coplanar", "raised"):
        tg = S.target(which)
        for kind in kinds:
            for v in dk.projected_views(tg, S.camera, S.T_base_cam, S.location_poses(), kind):
                twin = pnp.point_reflected_twin(v.T_cam_board)
                rows.append(
                    dict(
                        target=which,
                        points=kind,
                        location=v.location,
                        twin_reproj_px=pnp.reprojection_rms_px(S.camera, twin, v.P_obj, v.uv),
                    )
                )
    df = pd.DataFrame(rows)
    return df.pivot_table(
        index=["target", "points"], columns="location", values="twin_reproj_px", sort=False
    )[list(dk.LOCATIONS)].reset_index()


def ippe_branch_study(
    S: Setup, kind: str, noises_px: list[float], draws: int, rng: np.random.Generator
) -> pd.DataFrame:
    """The planar two-fold ambiguity on the coplanar target: how often IPPE's lower-error
    solution is the wrong branch (its rotation farther from the truth than the other one's)."""

    rows = []
    views = dk.projected_views(S.coplanar, S.camera, S.T_base_cam, S.location_poses(), kind)
    for sigma in noises_px:
        for v in views:
            wrong, ratio = 0, []
            for _ in range(draws):
                uv = v.uv + rng.normal(scale=sigma, size=v.uv.shape)
                sols = pnp.solve_pnp_all(v.P_obj, uv, S.camera, "ippe")
                if len(sols) < 2:
                    continue
                err = [
                    geo.rotation_angle_deg(s.T_cam_obj[:3, :3], v.T_cam_board[:3, :3])
                    for s in sols[:2]
                ]
                wrong += err[1] < err[0]
                ratio.append(sols[1].reproj_rms_px / max(sols[0].reproj_rms_px, 1e-12))
            rows.append(
                dict(
                    noise_px=sigma,
                    location=v.location,
                    wrong_branch_rate=wrong / draws,
                    median_err_ratio_2nd_1st=float(np.median(ratio)) if ratio else np.nan,
                )
            )
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------- conditioning
def conditioning_study(
    S: Setup,
    distances_m: list[float],
    noises_px: list[float],
    scales: list[float],
    kind: str,
    method: str,
    trials: int,
    rng: np.random.Generator,
    which: str = "raised",
    workers: int = 1,
) -> pd.DataFrame:
    """Lateral / range / yaw RMSE of ``method`` against the Cramer-Rao bound, frontal poses.
    ``workers``: see :func:`kpwork.docking.estimate_views` (the rows do not depend on it)."""
    rows = []
    for s in scales:
        tg = S.target(which).scaled(s)
        for d in distances_m:
            v = dk.projected_views(
                tg, S.camera, S.T_base_cam, [(f"{d} m", dk.T_world_base(0.0, d, 0.0))], kind
            )[0]
            for sigma in noises_px:
                df = dk.estimate_views(
                    [v], [method], S.camera, tg, S.T_base_cam, sigma, trials, rng, workers=workers
                )
                s_ = dk.summarize(df, ["method"]).iloc[0]
                bound = dk.docking_crlb(S.camera, v, tg, S.T_base_cam, sigma)
                rows.append(
                    dict(
                        scale=s,
                        distance_m=d,
                        noise_px=sigma,
                        lateral_rmse_cm=s_.lateral_rmse_cm,
                        lateral_crlb_cm=100 * bound[0],
                        lateral_rmse_over_crlb=s_.lateral_rmse_cm / (100 * bound[0]),
                        range_rmse_cm=s_.range_rmse_cm,
                        range_crlb_cm=100 * bound[1],
                        yaw_rmse_deg=s_.yaw_rmse_deg,
                        yaw_crlb_deg=np.degrees(bound[2]),
                        flip_rate=s_.flip_rate,
                    )
                )
    return pd.DataFrame(rows)


def efficiency_at_locations(
    S: Setup,
    which: str,
    kind: str,
    methods: list[str],
    sigma_px: float,
    trials: int,
    rng: np.random.Generator,
    poses: list[tuple[str, np.ndarray]] | None = None,
    workers: int = 1,
) -> pd.DataFrame:
    """Per location and method: lateral / range / yaw RMSE over their Cramer-Rao bounds.
    ``workers``: see :func:`kpwork.docking.estimate_views` (the rows do not depend on it)."""
    tg = S.target(which)
    rows = []
    for v in dk.projected_views(tg, S.camera, S.T_base_cam, poses or S.location_poses(), kind):
        bound = dk.docking_crlb(S.camera, v, tg, S.T_base_cam, sigma_px)
        df = dk.estimate_views(
            [v], methods, S.camera, tg, S.T_base_cam, sigma_px, trials, rng, workers=workers
        )
        for _, s in dk.summarize(df, ["method"]).iterrows():
            rows.append(
                dict(
                    location=v.location,
                    method=s.method,
                    lateral_rmse_cm=s.lateral_rmse_cm,
                    lateral_crlb_cm=100 * bound[0],
                    lateral_rmse_over_crlb=s.lateral_rmse_cm / (100 * bound[0]),
                    range_rmse_over_crlb=s.range_rmse_cm / (100 * bound[1]),
                    yaw_rmse_over_crlb=s.yaw_rmse_deg / np.degrees(bound[2]),
                    lateral_bias_cm=s.lateral_bias_cm,
                    flip_rate=s.flip_rate,
                )
            )
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------- intrinsics, ordering
def solver_cameras(S: Setup, P: Params) -> dict[str, Camera]:
    """The intrinsics a solver might be handed: the truth, and the errors seed 004 changed."""
    c = S.camera
    K_af, K_rc, K_pp = c.K.copy(), c.K.copy(), c.K.copy()
    K_af[0, 0] *= 1 + P.autofocus_focal_rel
    K_af[1, 1] *= 1 + P.autofocus_focal_rel
    K_rc[0, 0] *= 1 + P.recal_focal_rel
    K_rc[1, 1] *= 1 + P.recal_focal_rel
    K_pp[0, 2] += P.pp_offset_px
    d_rc = c.dist.copy()
    d_rc[0] += P.recal_k1_delta
    return {
        "true intrinsics": c,
        "distortion ignored": c.copy(dist=np.zeros(5)),
        f"autofocus: focal {100 * P.autofocus_focal_rel:+.0f} %": c.copy(K=K_af),
        (
            f"first calibration: focal {100 * P.recal_focal_rel:+.0f} %, k1 {P.recal_k1_delta:+.2f}"
        ): c.copy(K=K_rc, dist=d_rc),
        f"principal point {P.pp_offset_px:+.0f} px in x": c.copy(K=K_pp),
    }


# ---------------------------------------------------------------------- Monte Carlo
def flip_monte_carlo(
    S: Setup,
    which: str,
    kind: str,
    methods: list[str],
    trials: int,
    noise_px: tuple[float, float],
    range_m: tuple[float, float],
    lateral_frac: float,
    yaw_jitter_deg: float,
    rng: np.random.Generator,
    workers: int = 1,
) -> pd.DataFrame:
    """``trials`` random docking poses, each with its own noise level uniform in ``noise_px``;
    one row per trial and method (see :func:`kpwork.docking.estimate_views`).

    Every draw comes from ``rng`` here, in trial order, before any solve; the solves then run
    as one batch on ``workers`` processes (or a Dask cluster, :mod:`kpwork.parallel`), so the
    rows are the same whatever runs them."""
    tg = S.target(which)
    poses = dk.random_base_poses(trials, range_m, lateral_frac, yaw_jitter_deg, rng)
    sigmas = rng.uniform(*noise_px, size=trials)
    views = dk.projected_views(
        tg, S.camera, S.T_base_cam, [(f"mc{i}", T) for i, T in enumerate(poses)], kind
    )
    drawn = [
        (v, 0, dk.noisy_uv(v, float(sigma), rng)) for v, sigma in zip(views, sigmas, strict=True)
    ]
    rows = dk.solve_drawn(drawn, methods, S.camera, tg, S.T_base_cam, workers=workers)
    parts = []
    for i, (r, sigma) in enumerate(zip(rows, sigmas, strict=True)):
        df = pd.DataFrame(r)  # what estimate_views gives for the trial's one view and draw
        df["trial"] = i
        df["noise_px"] = sigma
        parts.append(df)
    out = pd.concat(parts, ignore_index=True)
    out["target"] = which
    out["points"] = kind
    return out
