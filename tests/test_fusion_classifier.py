"""FP-SVM (seed 003 §3): parity of the exported predictor with scikit-learn, pickle-free round trip,
leave-one-sequence-out helper."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.fusion.classifier import (
    FPConfig,
    FPModel,
    leave_one_sequence_out,
    loso_cross_validate,
    make_pipeline,
    train_fp_classifier,
)


def _data(n, seed):
    """Synthetic context features: FPs are small, uncrowded, unsupported boxes."""
    rng = np.random.default_rng(seed)
    y = (rng.uniform(size=n) < 0.75).astype(int)
    h = np.where(y == 1, rng.normal(90, 30, n), rng.normal(45, 20, n)).clip(5)
    overlap = rng.uniform(0, 1, n) * rng.uniform(size=n)
    crowd = np.where(y == 1, rng.gamma(2, 0.4, n), rng.gamma(1, 0.3, n))
    support = (rng.uniform(size=n) < np.where(y == 1, 0.9, 0.3)).astype(float)
    return np.column_stack([h, overlap, crowd, support]), y


def test_exported_model_matches_sklearn_pipeline():
    X, y = _data(900, 0)
    cfg = FPConfig(C=3.0)
    pipe = make_pipeline(cfg).fit(X, y)
    model = FPModel.from_pipeline(pipe)
    Xt, _ = _data(500, 1)
    np.testing.assert_allclose(model.decision_function(Xt), pipe.decision_function(Xt), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(model.keep(Xt), pipe.predict(Xt) == 1)
    # same through the trainer (no subsampling at this size)
    trained = train_fp_classifier(X, y, cfg)
    np.testing.assert_allclose(trained.decision_function(Xt), pipe.decision_function(Xt), atol=1e-9)


def test_save_load_round_trip_is_bit_identical(tmp_path):
    X, y = _data(700, 2)
    model = train_fp_classifier(X, y, FPConfig(max_tp_loss=0.05))
    path = model.save(tmp_path / "fp.npz")
    again = FPModel.load(path)
    Xt, _ = _data(300, 3)
    assert np.array_equal(again.decision_function(Xt), model.decision_function(Xt))
    assert np.array_equal(again.keep(Xt), model.keep(Xt))
    assert again.threshold == model.threshold and again.feature_names == model.feature_names
    assert again.info["n_tp"] == int((y == 1).sum())
    # the file holds only plain numeric / unicode arrays: it loads with pickling disabled
    with np.load(path, allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)


def test_load_rejects_pickled_and_foreign_files(tmp_path):
    bad = tmp_path / "evil.npz"
    np.savez(bad, mean=np.array([object()], dtype=object))
    with pytest.raises(InputError, match="evil.npz"):
        FPModel.load(bad)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(InputError, match="not a trackkit"):
        FPModel.load(other)


def test_max_tp_loss_sets_operating_point():
    X, y = _data(1500, 4)
    model = train_fp_classifier(X, y, FPConfig(max_tp_loss=0.04))
    assert model.info["train_tp_lost_pct"] == pytest.approx(4.0, abs=0.3)
    assert model.info["train_fp_removed_pct"] > 15.0


def test_subsampling_keeps_both_classes_and_is_seeded():
    X, y = _data(3000, 5)
    m1 = train_fp_classifier(X, y, FPConfig(max_train=500, seed=1))
    m2 = train_fp_classifier(X, y, FPConfig(max_train=500, seed=1))
    assert m1.info["n_fit"] <= 501
    assert np.array_equal(m1.support_vectors, m2.support_vectors)


def test_training_needs_both_classes():
    X, _ = _data(50, 6)
    with pytest.raises(InputError, match="both TP and FP"):
        train_fp_classifier(X, np.ones(50, dtype=int))
    # ignored rows (-1) are left out
    y = np.full(50, -1)
    y[:10] = 1
    with pytest.raises(InputError, match="0 FP"):
        train_fp_classifier(X, y)


def test_leave_one_sequence_out_trains_without_the_held_out_sequence():
    assert list(leave_one_sequence_out(["a", "b", "c"])) == [("a", ["b", "c"]), ("b", ["a", "c"]),
                                                            ("c", ["a", "b"])]
    feats, labels = {}, {}
    for k, s in enumerate(["s1", "s2", "s3"]):
        feats[s], labels[s] = _data(400, 10 + k)
    cv = loso_cross_validate(feats, labels, FPConfig())
    for s, r in cv.items():
        assert r["model"].info["trained_on"] == [t for t in feats if t != s]
        lab = labels[s]
        assert r["fp_removed_pct"] == pytest.approx(100 * (~r["keep"][lab == 0]).mean())
        assert r["tp_lost_pct"] == pytest.approx(100 * (~r["keep"][lab == 1]).mean())
        # the separable synthetic FPs are mostly found, few TPs lost
        assert r["fp_removed_pct"] > 30 and r["tp_lost_pct"] < 15


def test_feature_shape_checked():
    X, y = _data(200, 7)
    model = train_fp_classifier(X, y)
    with pytest.raises(InputError, match="features"):
        model.decision_function(X[:, :3])
    with pytest.raises(InputError, match="detections"):
        model.features([1], np.array([[0, 0, 10, 10.0]]))


def test_grouped_calibration_uses_out_of_fold_decisions():
    parts = [_data(500, 20 + k) for k in range(4)]
    X = np.concatenate([p[0] for p in parts])
    y = np.concatenate([p[1] for p in parts])
    groups = np.repeat(np.arange(4), 500)
    model = train_fp_classifier(X, y, FPConfig(max_tp_loss=0.05, calibrate_folds=2), groups=groups)
    assert model.info["calibration"] == "grouped 2-fold"
    # threshold = 5% quantile of TP decisions of models that did not see those rows
    from trackkit.fusion.classifier import _fit
    fold = groups % 2
    dec = np.concatenate([_fit(X[fold != f], y[fold != f], FPConfig(), model.feature_names, 0.0)
                          .decision_function(X[(fold == f) & (y == 1)]) for f in range(2)])
    assert model.threshold == pytest.approx(np.quantile(dec, 0.05))
    Xt, yt = _data(2000, 99)
    lost = (~model.keep(Xt[yt == 1])).mean()
    assert 0.01 < lost < 0.10
    assert train_fp_classifier(X, y, FPConfig(max_tp_loss=0.05)).info["calibration"] == "in-sample"
    q10 = model.at_tp_loss(0.10)
    assert q10.threshold == pytest.approx(np.quantile(dec, 0.10)) and q10.threshold > model.threshold
    assert model.at_tp_loss(0.05).threshold == pytest.approx(model.threshold)


def test_sequence_weighted_calibration_targets_mean_loss_over_sequences():
    # one big easy sequence and one small hard one (its TPs are smaller, like the FPs)
    Xa, ya = _data(1500, 31)
    Xb, yb = _data(120, 32)
    Xb[yb == 1, 0] *= 0.6
    X, y = np.concatenate([Xa, Xb]), np.concatenate([ya, yb])
    groups = np.repeat([0, 1], [len(ya), len(yb)])

    def losses(model):
        dec = model.decision_function(X)
        return [float((dec[(groups == g) & (y == 1)] <= model.threshold).mean()) for g in (0, 1)]

    cfg = FPConfig(max_tp_loss=0.05, calibrate_folds=0)
    box = train_fp_classifier(X, y, cfg, groups=groups)
    seq = train_fp_classifier(X, y, FPConfig(max_tp_loss=0.05, calibrate_folds=0, tp_loss_weight="sequence"),
                              groups=groups)
    assert box.info["calibration"] == "in-sample"
    assert seq.info["calibration"] == "in-sample, sequence-weighted"
    # box weighting: 5% of all TPs pooled; the small hard sequence loses much more than 5%
    lb = losses(box)
    assert (lb[0] * (ya == 1).sum() + lb[1] * (yb == 1).sum()) / (y == 1).sum() == pytest.approx(0.05, abs=0.01)
    assert lb[1] > 0.10
    # sequence weighting: the mean over the two sequences is 5%, so the threshold is lower
    assert np.mean(losses(seq)) == pytest.approx(0.05, abs=0.015)
    assert seq.threshold < box.threshold
    with pytest.raises(InputError, match="groups"):
        train_fp_classifier(X, y, FPConfig(max_tp_loss=0.05, tp_loss_weight="sequence"))
    with pytest.raises(InputError, match="tp_loss_weight"):
        train_fp_classifier(X, y, FPConfig(max_tp_loss=0.05, tp_loss_weight="frame"), groups=groups)


def test_weighted_quantiles_match_numpy_for_equal_weights():
    from trackkit.fusion.classifier import _weighted_quantiles

    v = np.random.default_rng(5).normal(size=37)
    q = np.linspace(0, 1, 11)
    np.testing.assert_allclose(_weighted_quantiles(v, q, np.full(37, 3.0)), np.quantile(v, q, method="hazen"))
    np.testing.assert_allclose(_weighted_quantiles(v, q), np.quantile(v, q))
    # integer weights = repeating the values
    w = np.arange(1, 38) % 4 + 1.0
    np.testing.assert_allclose(_weighted_quantiles(v, [0.02, 0.3, 0.77], w),
                               np.quantile(np.repeat(v, w.astype(int)), [0.02, 0.3, 0.77], method="hazen"),
                               atol=0.05)
