"""experiments/fill_follows_mask.py: marker quads moved and filled as masks."""

import importlib.util
from pathlib import Path

import numpy as np

_spec = importlib.util.spec_from_file_location(
    "fill_follows_mask", Path(__file__).parents[1] / "experiments" / "fill_follows_mask.py"
)
fm = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fm)


def test_moved_masks_move_each_quad_by_its_own_offset():
    sq = np.array([[-5, -5], [5, -5], [5, 5], [-5, 5]], float)
    quads = [sq + [20, 20], None, sq + [60, 30]]
    still = fm.moved_masks((50, 80), quads, np.zeros((3, 2)), 1.0)
    moved = fm.moved_masks((50, 80), quads, np.array([[3, 0], [9, 9], [0, -2]], float), 1.0)
    assert still.sum() == moved.sum() > 0  # the skipped quad adds nothing, shapes are kept
    np.testing.assert_array_equal(moved[:, 3:40], still[:, :37])  # the first quad 3 px right
    np.testing.assert_array_equal(moved[:48, 45:], still[2:, 45:])  # the other 2 px up
    ys, xs = np.nonzero(fm.moved_masks((50, 80), [sq + [20, 20]], np.zeros((1, 2)), 1.5))
    # 1.5x about its centre
    assert abs(xs.max() - xs.min() - 15) <= 1 and abs(ys.mean() - 20) <= 0.5


def test_quads_skip_hidden_keypoints():
    recs = [{"markers": [{"corners_px": [[0, 0], [1, 0], [1, 1], [0, 1]]}, {"corners_px": None}]}]
    q = fm.quads(recs, np.array([[True, False]]))
    assert q[0][1] is None and q[0][0].shape == (4, 2)
