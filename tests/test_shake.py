"""trackkit.datasets.shake: seeded platform shake of ground truth and candidates alike."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.core import Detections
from trackkit.datasets.shake import (
    SHAKE_LEVELS,
    ShakeConfig,
    apply_transform,
    derive_seed,
    shake_boxes,
    shake_detections,
    shake_sequence,
    shake_transforms,
)
from trackkit.errors import InputError

STRONG = ShakeConfig.level("strong")


def _centres(b: np.ndarray) -> np.ndarray:
    c = b[..., :3].copy()
    c[..., 1] -= b[..., 5] / 2.0
    return c


def _scene(n: int, k: int = 4, seed: int = 0):
    """A walking target (T, 7) and k candidates per frame around it (the target itself first)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    gt = np.column_stack([2.0 + 0.05 * t, np.full(n, 1.6), 12.0 + 0.1 * t, np.full(n, 0.8), np.full(n, 0.6),
                          np.full(n, 1.75), np.full(n, 0.4)])
    cands = []
    for f in range(n):
        b = np.repeat(gt[f:f + 1], k, 0)
        b[1:, [0, 2]] += rng.normal(0, 3.0, (k - 1, 2))
        b[1:, 6] += rng.normal(0, 1.0, k - 1)
        cands.append(Detections(np.tile([10.0, 20, 30, 60], (k, 1)), np.linspace(3, 0, k), np.ones(k, np.int64),
                                boxes3d=b, index=np.arange(f * k, (f + 1) * k)))
    return gt, cands


def test_levels_and_validation():
    assert set(SHAKE_LEVELS) == {"none", "strong"} and ShakeConfig.level("none").is_none
    assert not STRONG.is_none
    with pytest.raises(InputError, match="shake: unknown shake level 'wild'"):
        ShakeConfig.level("wild")
    with pytest.raises(InputError, match="dropout"):
        ShakeConfig(dropout=1.5)
    with pytest.raises(InputError, match="correlation"):
        ShakeConfig(correlation=1.0)
    with pytest.raises(InputError, match="std: .*three non-negative"):
        ShakeConfig(rot_std_deg=())


def test_derive_seed_is_stable_and_distinct():
    assert derive_seed(0, "0000", "Pedestrian", "1") == derive_seed(0, "0000", "Pedestrian", "1")
    assert derive_seed(0, "0000", "Pedestrian", "1") != derive_seed(0, "0000", "Pedestrian", "2")
    assert derive_seed(0, "0000", "Pedestrian", "1") != derive_seed(1, "0000", "Pedestrian", "1")
    assert 0 <= derive_seed(7, "x") < 2 ** 63
    assert derive_seed(0, "a", "b") == 3846167687619602431       # BLAKE2b: the same on every run / machine


def test_seeded_reproducibility():
    gt, cands = _scene(60)
    a_gt, a_c = shake_sequence(gt, cands, STRONG, seed=11)
    b_gt, b_c = shake_sequence(gt, cands, STRONG, seed=11)
    c_gt, _ = shake_sequence(gt, cands, STRONG, seed=12)
    np.testing.assert_array_equal(a_gt, b_gt)
    assert all(np.array_equal(x.boxes3d, y.boxes3d) and np.array_equal(x.index, y.index) for x, y in zip(a_c, b_c))
    assert not np.array_equal(a_gt, c_gt)
    tr = shake_transforms(60, STRONG, 11)
    np.testing.assert_array_equal(shake_boxes(gt, tr), a_gt)     # ground truth recomputable from (seed, n)


def test_none_is_identity():
    gt, cands = _scene(30)
    g, c = shake_sequence(gt, cands, ShakeConfig.level("none"), seed=5)
    np.testing.assert_array_equal(g, gt)
    assert all(x is y for x, y in zip(c, cands))
    tr = shake_transforms(30, ShakeConfig.level("none"), 5)
    assert not tr.burst.any() and not tr.angles.any() and not tr.translations.any()


def test_strong_statistics_over_a_long_run():
    """Fraction of shaken frames p_start / (p_start + p_stop), mean burst 1 / p_stop, per-axis std as set."""
    n = 200_000
    tr = shake_transforms(n, STRONG, seed=3)
    frac = tr.burst.mean()
    assert abs(frac - 0.15 / 0.40) < 0.01
    starts = np.flatnonzero(tr.burst[1:] & ~tr.burst[:-1]) + 1
    assert abs(tr.burst.sum() / len(starts) - 1 / 0.25) < 0.1
    b = tr.burst
    np.testing.assert_allclose(np.degrees(tr.angles[b]).std(0), STRONG.rot_std_deg, rtol=0.03)
    np.testing.assert_allclose(tr.translations[b].std(0), STRONG.trans_std_m, rtol=0.03)
    np.testing.assert_allclose(tr.translations[b].mean(0), 0.0, atol=0.01)
    # AR(1): within bursts consecutive offsets correlate by `correlation`; jump std equals offset std
    both = b[1:] & b[:-1]
    x0, x1 = tr.translations[:-1][both, 0], tr.translations[1:][both, 0]
    assert abs(np.corrcoef(x0, x1)[0, 1] - STRONG.correlation) < 0.02
    assert abs((x1 - x0).std() / STRONG.trans_std_m[0] - 1.0) < 0.05
    # calm frames are exactly untransformed
    assert not tr.angles[~b].any() and not tr.translations[~b].any()
    np.testing.assert_array_equal(tr.rotations[~b], np.broadcast_to(np.eye(3), (int((~b).sum()), 3, 3)))


def test_first_calm_frames_untouched():
    cfg = ShakeConfig(name="x", p_burst_start=1.0, p_burst_stop=0.0, rot_std_deg=(3, 2, 2),
                      trans_std_m=(0.3, 0.1, 0.3), dropout=0.5, calm_frames=5)
    gt, cands = _scene(20)
    g, c = shake_sequence(gt, cands, cfg, seed=1)
    np.testing.assert_array_equal(g[:5], gt[:5])
    assert all(c[t] is cands[t] for t in range(5))
    assert (np.abs(g[5:] - gt[5:]).sum(1) > 0).all()        # p_start 1, p_stop 0: every later frame shaken
    for seed in range(50):                                  # the default keeps the init frame calm
        assert not shake_transforms(10, STRONG, seed).burst[0]


def test_gt_and_candidates_share_one_rigid_transform_per_frame():
    gt, cands = _scene(300, k=5)
    g, c = shake_sequence(gt, cands, ShakeConfig(**{**STRONG.__dict__, "dropout": 0.0}), seed=4)
    tr = shake_transforms(300, STRONG, 4)
    assert tr.burst.sum() > 50
    for t in range(300):
        # the target is candidate 0: it moves exactly like the ground truth
        np.testing.assert_allclose(c[t].boxes3d[0], g[t], atol=1e-12)
        # relative geometry: centre distances and yaw differences are preserved, sizes unchanged
        before, after = _centres(cands[t].boxes3d), _centres(c[t].boxes3d)
        d0 = np.linalg.norm(before[:, None] - before[None], axis=-1)
        d1 = np.linalg.norm(after[:, None] - after[None], axis=-1)
        np.testing.assert_allclose(d1, d0, atol=1e-9)
        np.testing.assert_allclose(c[t].boxes3d[:, 3:6], cands[t].boxes3d[:, 3:6])
        dyaw = np.angle(np.exp(1j * (c[t].boxes3d[:, 6] - cands[t].boxes3d[:, 6])))
        np.testing.assert_allclose(dyaw, dyaw[0], atol=1e-9)
        if tr.burst[t]:
            np.testing.assert_allclose(dyaw[0], tr.angles[t, 0], atol=1e-12)
        # the transform is the documented one: p' = R p + d on the geometric centre
        want = _centres(cands[t].boxes3d) @ tr.rotations[t].T + tr.translations[t]
        np.testing.assert_allclose(after, want, atol=1e-9)
        assert np.array_equal(c[t].boxes, cands[t].boxes)   # 2D image boxes are not simulated


def test_dropouts_only_in_bursts_and_at_the_documented_rate():
    n, k = 4000, 6
    gt, cands = _scene(n, k=k)
    tr = shake_transforms(n, STRONG, 9)
    _, c = shake_sequence(gt, cands, STRONG, seed=9)
    kept = np.array([len(x) for x in c])
    assert (kept[~tr.burst] == k).all()
    assert (kept[tr.burst] <= k).all() and (kept[tr.burst] < k).any()
    assert abs(1 - kept[tr.burst].mean() / k - STRONG.dropout) < 0.02
    for t in np.flatnonzero(tr.burst)[:50]:                  # survivors keep their file rows (index)
        assert set(c[t].index.tolist()) <= set(cands[t].index.tolist())


def test_list_of_gt_arrays_and_errors():
    gt, cands = _scene(40)
    per_frame = [gt[t] for t in range(40)]
    g_arr, _ = shake_sequence(gt, cands, STRONG, seed=2)
    g_list, _ = shake_sequence(per_frame, cands, STRONG, seed=2)
    np.testing.assert_allclose(np.stack(g_list), g_arr)
    assert g_list[0].shape == (7,)
    with pytest.raises(InputError, match="gt_boxes_by_frame"):
        shake_sequence(gt[:10], cands, STRONG, seed=2)
    with pytest.raises(InputError, match="boxes"):
        shake_boxes(gt[:10], shake_transforms(40, STRONG, 0))
    with pytest.raises(InputError, match="candidates"):
        shake_detections(cands[:3], shake_transforms(40, STRONG, 0), STRONG, 0)


def test_apply_transform_upright_boxes():
    box = np.array([[1.0, 1.6, 10.0, 0.8, 0.6, 1.8, 3.1]])
    out = apply_transform(box, np.eye(3), np.array([0.5, 0.0, -1.0]), yaw=0.2)
    np.testing.assert_allclose(out[0, :6], [1.5, 1.6, 9.0, 0.8, 0.6, 1.8])
    assert -np.pi <= out[0, 6] < np.pi and abs(np.angle(np.exp(1j * (out[0, 6] - 3.3)))) < 1e-12
    assert apply_transform(np.zeros((0, 7)), np.eye(3), np.zeros(3), 0.0).shape == (0, 7)
