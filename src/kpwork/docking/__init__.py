"""Seed 004's docking scene: the logo board, a C920-like camera on a mobile base, the six
test locations, rendering, box corners from segmentation, and pose-error bookkeeping.

Frames (``T_a_b`` maps b into a):

* world ``W``: on the floor directly below the board centre; x to the right along the board
  (as a robot facing it sees it), y into the board, z up.
* board ``B`` (seed 004's ``K_logo``): origin at the board's upper-left corner, x right, y down,
  z into the board; the logos lie in z = 0 (a raised logo at z = -raise), the board face at
  z = +1 mm behind them. This is OpenCV's object convention, so ``solvePnP``'s ``tvec`` is the
  board origin in camera coordinates.
* base: x forward, y left, z up (REP 103), its origin on the floor under the camera, so the
  docking pose (lateral x, range, yaw) of base and camera coincide. The husky body is drawn
  behind that point.
* camera: OpenCV (x right, y down, z ahead) at ``cam_height_m``, looking along base x.

Docking pose: ``lateral`` = world x of the base, ``range`` = its distance in front of the board
plane (-y), ``yaw`` = heading, 0 facing the board squarely, positive turning left.

A package split along its sections to keep each file under 600 lines: :mod:`.scene` and
:mod:`.trials`."""

from .scene import (  # noqa: F401
    _HUSKY_BEHIND_M,
    _R_BASE_CAM,
    _R_W_B,
    LOCATIONS,
    DockScene,
    Location,
    T_base_cam,
    T_cam_board_at,
    T_world_base,
    Target,
    _logo_texture,
    _quiet_stdout,
    boxes_from_segmentation,
    c920,
    docking_from_estimate,
    docking_pose,
    facing_yaw,
    image_points,
    locations,
    projected_boxes,
)
from .trials import (  # noqa: F401
    Shot,
    View,
    _solve_one,
    docking_crlb,
    estimate_views,
    noisy_uv,
    projected_views,
    random_base_poses,
    read_position,
    render_shots,
    solve_drawn,
    summarize,
    views_from_shots,
)
