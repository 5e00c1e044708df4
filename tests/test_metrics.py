import numpy as np
import pytest

from kpwork import metrics as km


def test_pixel_errors_and_summary_by_hand():
    true = np.zeros((2, 2, 2))
    pred = np.array([[[3, 4], [0, 1]], [[6, 8], [100, 0]]], float)
    vis = np.array([[True, True], [True, False]])
    err = km.pixel_errors(pred, true, vis)
    np.testing.assert_allclose(err[~np.isnan(err)], [5, 1, 10])
    s = km.error_summary(err)
    assert s["err_mean_px"] == pytest.approx(16 / 3) and s["n_keypoints"] == 3
    assert s["within5"] == pytest.approx(1 / 3) and s["within10"] == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="no visible"):
        km.error_summary(np.full((2, 2), np.nan))


def test_pck_and_pdj_thresholds():
    err = np.array([[1.0, 9.0], [3.0, np.nan]])
    wh = np.array([[40.0, 30.0], [10.0, 10.0]])
    # PCK@0.2: thresholds 8 and 2 -> [1 ok, 9 no], [3 no]
    assert km.pck(err, wh, 0.2) == pytest.approx(1 / 3)
    # PDJ@0.05 of diagonals 50 and 14.1 -> thresholds 2.5 and 0.71
    assert km.pdj(err, wh, 0.05) == pytest.approx(1 / 3)


def _coco(area, K=3, n=4):
    imgs = [{"id": i, "file_name": f"{i}.png", "width": 640, "height": 480} for i in range(n)]
    anns = [
        {
            "id": i + 1,
            "image_id": i,
            "category_id": 1,
            "iscrowd": 0,
            "area": area,
            "bbox": [0, 0, 100, 100],
            "num_keypoints": K,
            "keypoints": sum([[100.0 + 10 * k, 200.0, 2] for k in range(K)], []),
        }
        for i in range(n)
    ]
    cats = [{"id": 1, "name": "r", "keypoints": [str(k) for k in range(K)], "skeleton": []}]
    return {"images": imgs, "annotations": anns, "categories": cats}


def test_oks_ap_against_hand_computed_similarities():
    area, sigma, K = 10000.0, 0.05, 3
    coco = _coco(area, K)
    gt = np.array([[100.0 + 10 * k, 200.0] for k in range(K)])
    perfect = np.repeat(np.column_stack([gt, np.ones(K)])[None], 4, 0)
    assert km.oks_ap(coco, perfect, [0, 1, 2, 3], [sigma] * K)["oks_ap"] == pytest.approx(1.0)
    # COCO: OKS = exp(-d^2 / (2 * area * (2 sigma)^2)); shift every keypoint so OKS = 0.62,
    # which passes the thresholds 0.50, 0.55, 0.60 of ten: AP = 0.3, AP50 = 1, AP75 = 0
    d = np.sqrt(-np.log(0.62) * 2 * area * (2 * sigma) ** 2)
    shifted = perfect.copy()
    shifted[..., 0] += d
    ap = km.oks_ap(coco, shifted, [0, 1, 2, 3], [sigma] * K)
    assert ap["oks_ap"] == pytest.approx(0.3, abs=1e-6)
    assert ap["oks_ap50"] == pytest.approx(1.0) and ap["oks_ap75"] == pytest.approx(0.0)
    with pytest.raises(ValueError, match="one OKS sigma per keypoint"):
        km.oks_ap(coco, perfect, [0, 1, 2, 3], [sigma] * 2)


def test_keypoint_bias_and_table_by_hand():
    true = np.zeros((3, 2, 2))
    pred = np.array(
        [[[1, 2, 0.9], [5, 5, 0.1]], [[3, -2, 0.8], [9, 9, 0.2]], [[2, 3, 0.5], [7, 1, 0.3]]], float
    )  # x, y, score
    vis = np.array([[True, False], [True, False], [True, True]])
    b = km.keypoint_bias(pred, true, vis)
    np.testing.assert_allclose(b, [[2, 1], [7, 1]])  # keypoint 1 only on image 2
    assert np.isnan(km.keypoint_bias(pred, true, np.zeros_like(vis))).all()
    t = km.keypoint_table(km.pixel_errors(pred[..., :2], true, vis), ["a", "b"], b)
    assert t.loc["a", "bias_x_px"] == 2 and t.loc["b", "bias_y_px"] == 1 and t.loc["b", "n"] == 1
    plain = km.keypoint_table(km.pixel_errors(pred[..., :2], true, vis), ["a", "b"])
    assert "bias_x_px" not in plain
