"""The ``kpwork`` command line: calibrate photos, convert camera files, detect keypoints,
recover joint angles, run a stage.

``kpwork <verb> --help`` says what each verb reads and writes. A user error (a missing file,
a bad board, too few views, a camera file that does not parse) ends with one line on stderr
naming the file and the problem, and exit status 2; a failed stage run exits 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from . import camera_formats as cf

# What a verb reports as a user error (one line, no traceback); anything else is a bug.
_USER_ERRORS = (
    FileNotFoundError,
    IsADirectoryError,
    PermissionError,
    ValueError,
    RuntimeError,
    KeyError,
    json.JSONDecodeError,
)


class UserError(Exception):
    """A problem with the user's input, reported as one line."""


# ---------------------------------------------------------------------- calibrate
def _split_left_right(files: list[Path]) -> tuple[list[Path], list[Path]]:
    left = [f for f in files if "left" in f.stem.lower()]
    right = [f for f in files if "right" in f.stem.lower()]
    rest = [f.name for f in files if f not in left and f not in right]
    if not left or not right or rest:
        raise UserError(
            "--stereo without --right takes one set of images whose names say "
            f"'left' or 'right'; found {len(left)} left, {len(right)} right"
            + (f", and {rest[:5]} with neither" if rest else "")
        )
    return left, right


def _out_paths(out: Path, fmt: str, stereo: bool) -> dict[str, Path]:
    if not stereo or fmt == "json":
        return {"": out}
    return {s: out.with_name(f"{out.stem}_{s}{out.suffix}") for s in ("left", "right")}


def cmd_calibrate(a) -> int:
    from . import photo_calibration as pc
    from .calibration import save_stereo

    board = pc.parse_board(a.board)
    files = pc.list_images(a.images)
    out = Path(a.output)
    fmt = a.format or cf.guess_format(out)
    kw = dict(
        detector=a.detector,
        model=a.model,
        fix_k3=a.fix_k3,
        min_views=a.min_views,
        subpix_win=a.subpix_win,
    )
    if a.stereo or a.right:
        left, right = (files, pc.list_images(a.right)) if a.right else _split_left_right(files)
        st = pc.calibrate_stereo_photos(left, right, board, a.pair_regex, **kw)
        paths = _out_paths(out, fmt, True)
        if fmt == "json":
            save_stereo(out, st.left.camera, st.right.camera)
        else:
            cf.save(st.left.camera, paths["left"], fmt)
            cf.save(st.right.camera, paths["right"], fmt)
        for side, r in (("left", st.left), ("right", st.right)):
            _report_mono(side, r)
        print(
            f"stereo: {len(st.pairs)} pair(s), RMS {st.rms_px:.4f} px, baseline "
            f"{1000 * np.linalg.norm(st.T_right_left[:3, 3]):.2f} mm; corner order reversed "
            f"in {st.flipped or 'none'}; unpaired: {st.unpaired or 'none'}"
        )
        if not cf.holds_pose(fmt):
            print(
                f"note: {fmt} files hold no pose: the right camera's T_right_left is in "
                "the JSON format only",
                file=sys.stderr,
            )
        print("wrote " + ", ".join(str(p) for p in paths.values()))
        return 0
    res = pc.calibrate_photos(files, board, name=out.stem, **kw)
    _report_mono("camera", res)
    cf.save(res.camera, out, fmt)
    print(f"wrote {out} ({fmt})")
    return 0


def _report_mono(label: str, r) -> None:
    c = r.camera
    print(
        f"{label}: {len(r.used)} view(s) used, RMS {r.rms_px:.4f} px; fx {c.fx:.3f} fy "
        f"{c.fy:.3f} cx {c.cx:.3f} cy {c.cy:.3f} dist {np.round(c.dist, 6).tolist()}"
    )
    print(f"{label}: no board found in {r.skipped or 'none'}")


# ---------------------------------------------------------------------- convert
def cmd_convert(a) -> int:
    src = Path(a.input)
    cam = cf.load(src, a.from_format, a.camera_id)
    fmt = a.format or cf.guess_format(a.output)
    cf.save(cam, a.output, fmt)
    if not cf.holds_pose(fmt) and not np.array_equal(cam.T_cam_world, np.eye(4)):
        print(
            f"note: {fmt} files hold no pose: T_cam_world of {src} is not in {a.output}",
            file=sys.stderr,
        )
    print(f"wrote {a.output} ({fmt}, {cam.distortion_model})")
    return 0


# ---------------------------------------------------------------------- detect
def _image_id(path: Path, index: int) -> int:
    return int(path.stem) if path.stem.isdigit() else index


def cmd_detect(a) -> int:
    import cv2
    from tqdm.auto import tqdm

    from .detector import DetectorError, load_with_passes
    from .photo_calibration import list_images

    files = list_images(a.images)
    det = load_with_passes(a.checkpoint, a.passes)
    if a.robot:
        from .torchkit import check_robot

        check_robot(a.checkpoint, det.meta, a.robot, DetectorError)
    ids = [_image_id(f, i) for i, f in enumerate(files)]
    if len(set(ids)) != len(ids):
        ids = list(range(len(files)))
    results = []
    for f, image_id in zip(
        tqdm(files, desc="detect", file=sys.stderr, disable=a.quiet), ids, strict=True
    ):
        img = cv2.imread(str(f), cv2.IMREAD_COLOR)  # grey files come back as 3 equal channels
        if img is None:
            raise UserError(f"cannot read image {f}")
        try:
            kp = det.predict(np.ascontiguousarray(img[..., ::-1]))  # (K, 3) x, y, score
        except DetectorError as e:
            raise UserError(f"image {f}: {e}") from None
        results.append(
            {
                "image_id": image_id,
                "file_name": f.name,
                "category_id": 1,
                "keypoints": [round(float(v), 4) for v in kp.ravel()],
                "score": float(np.mean(kp[:, 2])),
            }
        )
    from .fileio import atomic_write_text

    atomic_write_text(a.output, json.dumps(results, indent=1))
    print(f"wrote {a.output}: {len(results)} image(s), {det.cfg.n_keypoints} keypoints each")
    return 0


# ---------------------------------------------------------------------- joints
def _read_keypoints(path: Path) -> list[dict]:
    try:
        doc = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise UserError(f"keypoints file {path} does not exist") from None
    except json.JSONDecodeError as e:
        raise UserError(f"keypoints file {path} is not JSON: {e}") from None
    if isinstance(doc, dict) and "annotations" in doc:  # a COCO ground-truth file
        doc = doc["annotations"]
    if not isinstance(doc, list) or not all(isinstance(r, dict) and "keypoints" in r for r in doc):
        raise UserError(
            f"keypoints file {path}: expected COCO keypoint results (a list of "
            "objects with 'image_id' and 'keypoints')"
        )
    return doc


def cmd_joints(a) -> int:
    from . import kinematics as kin
    from . import pose
    from .fileio import atomic_write_text
    from .robots import load_spec

    spec = load_spec(a.robot)
    cam = cf.load(a.camera)
    if cam.dist.size != 5:
        raise UserError(
            f"camera {a.camera}: the joint solver takes the 5-term distortion "
            f"model, this camera has {cam.distortion_model}"
        )
    chain = kin.chain_from_spec(spec)
    T_cam_base = cam.T_cam_world @ spec.T_world_base  # as notebook 05: camera JSON from 01
    model = kin.ProjectionModel(cam, T_cam_base, chain)
    lo, hi = spec.sample_range[:, 0], spec.sample_range[:, 1]
    rng = np.random.default_rng(a.seed)
    # the keypoints alone rarely pin a far-off start to the right branch: several starts in
    # the robot's sample range, the lowest residual kept
    starts = [(lo + hi) / 2] + [lo + (hi - lo) * rng.random(spec.dof) for _ in range(a.starts)]
    K = chain.n_keypoints
    out = []
    for r in _read_keypoints(Path(a.keypoints)):
        kp = np.asarray(r["keypoints"], dtype=float)
        if kp.size != 3 * K:
            raise UserError(
                f"keypoints file {a.keypoints}: image {r.get('image_id')} has "
                f"{kp.size // 3} keypoints, robot {a.robot!r} has {K} "
                f"({chain.names})"
            )
        kp = kp.reshape(K, 3)
        # COCO results carry a score in the third value, ground truth a visibility flag (2)
        vis = (kp[:, 2] >= a.min_score) & np.all(np.isfinite(kp[:, :2]), axis=1)
        row = {
            "image_id": r.get("image_id"),
            "file_name": r.get("file_name"),
            "joint_names": list(spec.active_joints),
            "n_visible": int(vis.sum()),
        }
        best = None
        err = ""
        for th0 in starts:
            try:
                s = pose.joint_angles(kp[:, :2], vis, cam, T_cam_base, chain, th0, model=model)
            except pose.PoseError as e:
                err = str(e)
                continue
            if best is None or s.rms_px < best.rms_px:
                best = s
        if best is None:
            row.update(theta_rad=None, theta_deg=None, rms_px=None, error=err)
        else:
            row.update(
                theta_rad=best.theta.tolist(),
                theta_deg=np.degrees(best.theta).tolist(),
                rms_px=best.rms_px,
                underdetermined=best.underdetermined,
                std_deg=np.degrees(np.sqrt(np.diag(best.cov))).tolist(),
                error="",
            )
        out.append(row)
        shown = "  ".join(f"{v:8.3f}" for v in row["theta_deg"]) if row["theta_deg"] else err
        print(f"image {row['image_id']}: {shown}")
    if a.output:
        atomic_write_text(a.output, json.dumps(out, indent=1))
        print(
            f"wrote {a.output}: {len(out)} solve(s), joints {list(spec.active_joints)} "
            f"(degrees in theta_deg)"
        )
    return 0


# ---------------------------------------------------------------------- run
def cmd_run(a) -> int:
    from . import run

    return run.main(
        [a.stage, "--profile", a.profile] + (["--params", a.params] if a.params else [])
    )


# ---------------------------------------------------------------------- parser
def _subpix_win(text: str):
    if text == "auto":
        return text
    try:
        w = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not 'auto' or a whole number") from None
    if w < 1:
        raise argparse.ArgumentTypeError(f"half-window {w} must be at least 1 px")
    return w


def build_parser() -> argparse.ArgumentParser:
    from .params import PROFILES

    ap = argparse.ArgumentParser(prog="kpwork", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="verb", required=True, metavar="VERB")

    c = sub.add_parser(
        "calibrate",
        help="calibrate a camera (or a stereo pair) from photos of a board",
        description="Reads photos of a calibration board (PNG, JPEG, ...; colour or grey; "
        "one size), finds the board in each and calibrates with OpenCV. Writes the camera "
        "to OUTPUT in --format (JSON: kpwork's camera JSON, or for --stereo one JSON with "
        "cam0 and cam1; other formats: OUTPUT_left and OUTPUT_right for --stereo). Prints "
        "the RMS reprojection error and the views where no board was found.",
    )
    c.add_argument("images", nargs="+", help="image files, folders or glob patterns")
    c.add_argument(
        "--board",
        required=True,
        help="checkerboard:COLSxROWS:SQUARE_M (inner corners, square side in m), "
        "or charuco:SQUARESXxSQUARESY:SQUARE_M:MARKER_M[:DICT_4X4_100]",
    )
    c.add_argument("-o", "--output", required=True, help="camera file to write")
    c.add_argument(
        "--format",
        choices=cf.FORMATS,
        default=None,
        help="file format (default: from OUTPUT's suffix; .yaml is OpenCV's)",
    )
    c.add_argument(
        "--stereo",
        action="store_true",
        help="a stereo pair: left and right images by --right, or by 'left' / "
        "'right' in the file names",
    )
    c.add_argument("--right", nargs="+", default=None, help="the right camera's images")
    c.add_argument(
        "--pair-regex",
        default=r"(\d+)",
        help="pairs left and right images by its first group, matched against "
        "the file name without its suffix (default: the number in the name, so "
        "left01 pairs with right01)",
    )
    c.add_argument(
        "--detector",
        choices=("classic", "sb"),
        default="classic",
        help="checkerboard corners: OpenCV's findChessboardCorners + cornerSubPix "
        "(classic) or findChessboardCornersSB (sb)",
    )
    c.add_argument(
        "--subpix-win",
        type=_subpix_win,
        default="auto",
        help="cornerSubPix half-window in px of the classic detector, or auto "
        "(default: 11, smaller where the corners are closer than 23 px)",
    )
    c.add_argument(
        "--model",
        choices=("plumb_bob", "rational"),
        default="plumb_bob",
        help="distortion model: 5 terms or OpenCV's rational 8",
    )
    c.add_argument("--fix-k3", action="store_true", help="hold k3 at 0")
    c.add_argument("--min-views", type=int, default=3, help="fewest views with a board")
    c.set_defaults(func=cmd_calibrate)

    v = sub.add_parser(
        "convert",
        help="convert a camera file between formats",
        description="Reads a camera from INPUT (kpwork JSON, OpenCV FileStorage YAML, ROS "
        "camera_info YAML or COLMAP cameras.txt) and writes it to OUTPUT in --format. ROS "
        "and COLMAP files hold no pose (T_cam_world).",
    )
    v.add_argument("input", help="camera file to read")
    v.add_argument("output", help="camera file to write")
    v.add_argument(
        "--format",
        choices=cf.FORMATS,
        default=None,
        help="OUTPUT's format (default: from its suffix)",
    )
    v.add_argument(
        "--from",
        dest="from_format",
        choices=cf.FORMATS,
        default=None,
        help="INPUT's format (default: from its suffix and content)",
    )
    v.add_argument(
        "--camera-id",
        type=int,
        default=None,
        help="which camera of a COLMAP cameras.txt with several",
    )
    v.set_defaults(func=cmd_convert)

    d = sub.add_parser(
        "detect",
        help="run a trained keypoint detector on images",
        description="Reads a detector checkpoint (notebook 04's detector_<robot>_<condition>"
        ".pt) and RGB images of the size it was trained on; writes COCO keypoint results "
        "JSON to OUTPUT: per image image_id (the file's number, else its index), file_name, "
        "category_id 1, keypoints [x, y, score, ...] in pixels and score (their mean).",
    )
    d.add_argument("images", nargs="+", help="image files, folders or glob patterns")
    d.add_argument("--checkpoint", "--model", required=True, help="detector checkpoint (.pt)")
    d.add_argument("-o", "--output", required=True, help="COCO results JSON to write")
    d.add_argument(
        "--passes",
        default="checkpoint",
        choices=("checkpoint", "no_wide", "coarse_only"),
        help="pass schedule (kpwork.detector.apply_passes)",
    )
    d.add_argument("--robot", default=None, help="refuse a checkpoint trained for another robot")
    d.add_argument("--quiet", action="store_true", help="no progress bar")
    d.set_defaults(func=cmd_detect)

    j = sub.add_parser(
        "joints",
        help="joint angles from detected keypoints",
        description="Reads COCO keypoint results (kpwork detect's output, or a COCO "
        "keypoints file's annotations) and a camera file whose T_cam_world places it in the "
        "world frame (notebook 01's camera.json); solves each image's joint angles by least "
        "squares on the reprojection error (kpwork.pose.joint_angles) with the robot placed "
        "as in assets/robots.yaml. Prints degrees; --output writes JSON (radians and degrees, "
        "RMS px, 1-sigma in degrees for 1 px noise).",
    )
    j.add_argument("keypoints", help="COCO keypoint results JSON")
    j.add_argument("--robot", required=True, help="robot name in assets/robots.yaml")
    j.add_argument("--camera", required=True, help="camera file (any format that holds a pose)")
    j.add_argument("-o", "--output", default=None, help="joint angles JSON to write")
    j.add_argument(
        "--min-score",
        type=float,
        default=0.5,
        help="keypoints scored below this are left out (default 0.5)",
    )
    j.add_argument(
        "--starts",
        type=int,
        default=4,
        help="random starts beside the centre of the sample range (default 4)",
    )
    j.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    j.set_defaults(func=cmd_joints)

    r = sub.add_parser(
        "run",
        help="run one stage notebook (python -m kpwork.run)",
        description="Validates params/<profile>/<stage>.yaml, executes notebooks/<stage>.ipynb "
        "with papermill and writes reports/<stage>.ipynb, .html and reports/metrics/"
        "<stage>.json (under reports/<profile>/ for other profiles).",
    )
    r.add_argument("stage", help="notebook stem, e.g. 01_camera_calibration")
    r.add_argument("--profile", default="default", choices=PROFILES)
    r.add_argument("--params", default=None, help="YAML instead of params/<profile>/<stage>.yaml")
    r.set_defaults(func=cmd_run)
    return ap


def main(argv: list[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    try:
        return a.func(a)
    except (UserError, *_USER_ERRORS) as e:
        msg = e.strerror + f": {e.filename}" if isinstance(e, OSError) and e.filename else e
        print(f"kpwork {a.verb}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
