import cv2
import numpy as np
import pytest

from kpwork import exemplar as ex
from kpwork import markers as mk

SIDE = 24.0  # the marker's side in the texture's own frame (pixels)


def texture(seed: int) -> np.ndarray:
    """A smooth random (160, 160, 3) texture, the marker's square at its centre."""
    r = np.random.default_rng(seed)
    t = cv2.GaussianBlur(r.uniform(0, 255, (160, 160, 3)).astype(np.float32), (0, 0), 4)
    t = (t - t.mean()) * 4 + 128
    return np.clip(t, 0, 255).astype(np.uint8)


def view(
    tex: np.ndarray,
    angle: float,
    centre=(64.0, 62.0),
    scale: float = 1.0,
    gain: float = 1.0,
    offset: float = 0.0,
):
    """The texture turned by ``angle`` (rad) and scaled about its centre, placed at
    ``centre`` in a (128, 128) image: (image, the marker's (4, 2) corners)."""
    c, s = np.cos(angle) * scale, np.sin(angle) * scale
    A = np.array([[c, -s, centre[0] - 80 * c + 80 * s], [s, c, centre[1] - 80 * s - 80 * c]])
    img = cv2.warpAffine(
        tex, A, (128, 128), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    ).astype(np.float32)
    sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float) * SIDE / 2 + 80
    corners = sq @ A[:, :2].T + A[:, 2]
    return np.clip(img * gain + offset, 0, 255).astype(np.uint8), corners


def bank_of(texs_angles, **kw) -> ex.ExemplarBank:
    bank = ex.ExemplarBank(**kw)
    for key, (tex, a) in enumerate(texs_angles):
        img, c = view(tex, a, centre=(60.0 + 3 * np.sin(a), 66.0))
        bank.add(img, [(7, c)], key=key)
    return bank


def inner(mask: np.ndarray, px: int = 2) -> np.ndarray:
    """The mask eroded by ``px``: where a fill's bilinear warps see no border effect."""
    return cv2.erode(mask.astype(np.uint8), np.ones((2 * px + 1,) * 2, np.uint8)) > 0


def test_a_part_that_turns_and_moves_is_filled_from_its_other_poses():
    tex = texture(0)
    bank = bank_of([(tex, a) for a in np.linspace(-1.2, 1.2, 9)], k=2)
    truth, c = view(tex, 0.37, scale=1.05)
    mask = mk.mask(truth.shape[:2], [c], 1.5) > 0
    marked = truth.copy()
    marked[mask] = 0  # what the marker hid
    out = bank.fill(marked, mask, [(7, c)])
    np.testing.assert_array_equal(out[~mask], marked[~mask])
    err = np.abs(out.astype(float) - truth)[inner(mask)]
    assert err.mean() < 4.0, err.mean()
    # the unmasked image says nothing of the marker: a blank fill would miss by far more
    blank = np.abs(truth.astype(float) - truth[mask].mean())[inner(mask)].mean()
    assert blank > 4 * err.mean(), (blank, err.mean())


def test_the_ring_picks_the_part_that_matches_and_the_gain_is_fitted():
    a, b = texture(1), texture(2)
    bank = bank_of([(a, 0.1), (b, 0.4), (b, -0.2)], k=1)
    truth, c = view(a, 0.25, gain=1.3, offset=-20.0)  # another light
    mask = mk.mask(truth.shape[:2], [c], 1.5) > 0
    best, gain, offset, rms = bank.rank(truth, mask, 7, c)
    assert best.tolist() == [0]
    np.testing.assert_allclose(gain[0], 1.3, atol=0.06)
    np.testing.assert_allclose(offset[0], -20.0, atol=8.0)
    out = bank.fill(truth, mask, [(7, c)])
    assert np.abs(out.astype(float) - truth)[inner(mask)].mean() < 5.0


def test_an_entry_of_the_same_pose_fits_exactly_with_its_gain():
    tex = texture(3)
    bank = bank_of([(tex, 0.2), (tex, -0.6)], k=2)
    img, c = view(tex, 0.2, centre=(60.0 + 3 * np.sin(0.2), 66.0), gain=0.8, offset=30.0)
    mask = mk.mask(img.shape[:2], [c], 1.5) > 0
    best, gain, offset, rms = bank.rank(img, mask, 7, c)
    assert best[0] == 0 and rms[0] < 0.6 and rms[0] <= rms[1]
    np.testing.assert_allclose(gain[0], 0.8, atol=0.01)
    np.testing.assert_allclose(offset[0], 30.0, atol=1.5)


def test_exclude_keeps_a_configuration_out_of_its_own_fill():
    tex = texture(4)
    bank = bank_of([(tex, 0.0), (tex, 0.9)], k=1)
    img, c = view(tex, 0.0, centre=(60.0, 66.0))
    mask = mk.mask(img.shape[:2], [c], 1.5) > 0
    assert bank.rank(img, mask, 7, c)[0].tolist() == [0]
    assert bank.rank(img, mask, 7, c, exclude=0)[0].tolist() == [1]
    one = bank_of([(tex, 0.0)], k=3)
    with pytest.raises(ex.ExemplarError, match="no exemplar left"):
        one.rank(img, mask, 7, c, exclude=0)
    out, done = one.fill(img, mask, [(7, c)], exclude=0, covered=True)
    assert not done.any()
    out, done = one.fill(img, mask, [(7, c)], covered=True)
    np.testing.assert_array_equal(done, mask)


def test_each_masked_pixel_goes_to_its_nearest_marker():
    a = texture(5)
    bank = ex.ExemplarBank(k=1)
    img, c = view(a, 0.0)
    bank.add(img, [(1, c), (2, c + [0.0, 0.0])])
    mask = mk.mask(img.shape[:2], [c], 1.5) > 0
    far = c + [200.0, 0.0]  # a second marker's share is empty: the first fills the mask
    out = bank.fill(img, mask, [(1, c), (2, far)])
    assert np.abs(out.astype(float) - img)[inner(mask)].mean() < 1.0


def test_bad_inputs():
    with pytest.raises(ex.ExemplarError, match="k"):
        ex.ExemplarBank(k=0)
    bank = ex.ExemplarBank()
    with pytest.raises(ex.ExemplarError, match="uint8"):
        bank.add(np.zeros((8, 8, 3), np.float32), [])
    tex = texture(6)
    img, c = view(tex, 0.0)
    bank.add(img, [(3, c)])
    mask = mk.mask(img.shape[:2], [c], 1.5) > 0
    with pytest.raises(ex.ExemplarError, match="id 9"):
        bank.rank(img, mask, 9, c)
    out, done = bank.fill(img, mask, [(9, c)], covered=True)  # an id never trained on
    assert not done.any()
    np.testing.assert_array_equal(out, img)
    with pytest.raises(ex.ExemplarError, match="degenerate"):
        bank.fill(img, mask, [(3, np.repeat(c[:1], 4, 0))])
    with pytest.raises(ex.ExemplarError, match=r"\(4, 2\)"):
        bank.fill(img, mask, [(3, c[:3])])
    with pytest.raises(ex.ExemplarError, match="ring pixels"):
        bank.rank(img, np.ones(img.shape[:2], bool), 3, c)
    with pytest.raises(ex.ExemplarError, match="mask"):
        bank.fill(img, mask[:-1], [(3, c)])
    np.testing.assert_array_equal(bank.fill(img, np.zeros_like(mask), [(3, c)]), img)


def test_threads_fill_exactly_as_one():
    a, b = texture(7), texture(8)
    bank1 = ex.ExemplarBank(k=2)
    bank2 = ex.ExemplarBank(k=2, workers=2)
    for ang in (-0.4, 0.0, 0.5):
        img1, c1 = view(a, ang, centre=(40.0, 40.0), scale=0.6)
        img2, c2 = view(b, ang, centre=(90.0, 88.0), scale=0.6)
        img = np.where(np.arange(128)[None, :, None] < 64, img1, img2).astype(np.uint8)
        for bank in (bank1, bank2):
            bank.add(img, [(1, c1), (2, c2)])
    q1, c1 = view(a, 0.2, centre=(40.0, 40.0), scale=0.6)
    q2, c2 = view(b, 0.2, centre=(90.0, 88.0), scale=0.6)
    q = np.where(np.arange(128)[None, :, None] < 64, q1, q2).astype(np.uint8)
    mask = mk.mask(q.shape[:2], [c1, c2], 1.5) > 0
    one, two = (bk.fill(q, mask, [(1, c1), (2, c2)], covered=True) for bk in (bank1, bank2))
    np.testing.assert_array_equal(one[0], two[0])
    np.testing.assert_array_equal(one[1], two[1])
    assert one[1].sum() == mask.sum()
