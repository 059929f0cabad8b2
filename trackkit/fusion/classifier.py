"""False-positive classifier on bounding-box context (Breuers et al., seed ``003_dfee718529244d9b.txt``
§3 and §5.1): a per-tracker RBF SVM that labels each output box as TP (keep) or FP (drop).

Training uses scikit-learn (``StandardScaler`` + ``SVC(kernel="rbf")``). Prediction and
persistence use :class:`FPModel`, a pickle-free export of the fitted pipeline:

* **What is stored** (``.npz`` written with ``allow_pickle=False``): the scaler's ``mean_`` and
  ``scale_``, the SVC's ``support_vectors_`` (in scaled space), ``dual_coef_``, ``intercept_`` and the
  resolved ``gamma``, the decision threshold, and a JSON header (feature names, feature config,
  training summary, format version).
* **Why**: ``pickle``/``joblib`` files run arbitrary code when loaded and break across
  scikit-learn versions. These arrays are plain numbers; loading them cannot execute anything.
* **How it predicts**: the RBF decision function
  ``f(x) = sum_i a_i exp(-gamma |z - s_i|^2) + b`` with ``z = (x - mean) / scale``, evaluated in
  NumPy. The same code runs before and after a save/load round trip, so predictions after reload
  are bit-identical; the tests also check it against ``Pipeline.decision_function`` (to 1e-9).

Labels: 1 = TP (the box matches ground truth at IoU 0.5 in the CLEAR matching of the evaluator),
0 = FP; rows labelled -1 (matched to ignore regions / distractors) are left out of training.
"""
from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..errors import InputError, check_range
from ..io.npz import npz_shapes
from .features import FEATURE_NAMES, FeatureConfig, context_features
from .features import feature_names as _feature_names

__all__ = [
    "FORMAT_VERSION",
    "DecisionStream",
    "FPConfig",
    "FPModel",
    "leave_one_sequence_out",
    "loso_cross_validate",
    "make_pipeline",
    "train_fp_classifier",
]

FORMAT_VERSION = 1
_CHUNK = 4096

#: what :meth:`FPModel.load` accepts (checked from the array headers, before anything is
#: decompressed: a small compressed file must not make the loader allocate gigabytes)
MAX_FEATURES = 64
MAX_SUPPORT_VECTORS = 1_000_000
MAX_MODEL_VALUES = 16_000_000   # support_vectors values (128 MB as float64)
MAX_HEADER_CHARS = 1_000_000
_ARRAYS = ("mean", "scale", "support_vectors", "dual_coef", "header")


@dataclass(frozen=True)
class FPConfig:
    """SVM training parameters.

    Attributes:
        C: SVC regularisation.
        gamma: RBF width (``"scale"`` = sklearn's ``1 / (n_features * X.var())`` on scaled features).
        class_weight: ``None`` or ``"balanced"`` (FPs are the minority class).
        threshold: decision value below which a box is dropped (0 = the SVM's own boundary).
        max_tp_loss: if set, the threshold is instead lowered/raised so that this fraction of the
            training TPs falls below it (a recall-preserving operating point; seed Table 2 loses ~5%).
            With ``groups`` (the sequence of each row) and ``calibrate_folds >= 2``, the TP decision
            values come from a grouped k-fold over the training sequences (out-of-sample, so the
            loss on new sequences is what was asked for); otherwise from the fitted model itself.
        calibrate_folds: number of sequence-grouped folds of that calibration (0 = in-sample).
        tp_loss_weight: how the training TPs are counted in that quantile. ``"box"``: every TP box once
            (the loss over all boxes pooled). ``"sequence"`` (needs ``groups``): every training sequence
            weighs 1 in total, so the threshold loses ``max_tp_loss`` of the TPs *on average over
            sequences*, the quantity issue 6's target is stated in. Matters when sequences hold very
            different numbers of TPs (KITTI Pedestrian: 6 to 526 per sequence): the box-weighted quantile
            follows the big sequences, and the small ones, whose TPs are atypical, lose far more.
        max_train: largest training set; bigger sets are subsampled (stratified, seeded) to bound the
            SVC's O(n^2) fit.
        seed: subsampling seed.
        features: :class:`~trackkit.fusion.features.FeatureConfig` used to compute the inputs.
    """

    C: float = 1.0
    gamma: float | str = "scale"
    class_weight: str | None = None
    threshold: float = 0.0
    max_tp_loss: float | None = None
    calibrate_folds: int = 3
    tp_loss_weight: str = "box"
    max_train: int = 6000
    seed: int = 0
    features: FeatureConfig = field(default_factory=FeatureConfig)

    def __post_init__(self) -> None:
        """Range checks (issue 17 case 5): scikit-learn's own errors for ``C <= 0`` etc. are not
        user-facing; NaN / inf are refused everywhere."""
        check_range(self.C, "C", 0, 1e6, lo_open=True)
        if not (isinstance(self.gamma, str) and self.gamma in ("scale", "auto")):
            if isinstance(self.gamma, str):
                raise InputError(f"gamma must be 'scale', 'auto' or a number > 0, got {self.gamma!r}", field="gamma")
            check_range(self.gamma, "gamma", 0, 1e6, lo_open=True)
        if self.class_weight not in (None, "balanced"):
            raise InputError(f"class_weight must be None or 'balanced', got {self.class_weight!r}",
                             field="class_weight")
        check_range(self.threshold, "threshold", -1e6, 1e6)
        if self.max_tp_loss is not None:
            check_range(self.max_tp_loss, "max_tp_loss", 0, 1, hi_open=True)
        check_range(self.calibrate_folds, "calibrate_folds", 0, 1000)
        check_range(self.max_train, "max_train", 2, 1_000_000)


def make_pipeline(config: FPConfig = FPConfig()):
    """The scikit-learn pipeline the FP-SVM is trained with: ``StandardScaler`` + RBF ``SVC``."""
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    return Pipeline([("scale", StandardScaler()),
                     ("svm", SVC(kernel="rbf", C=config.C, gamma=config.gamma,
                                 class_weight=config.class_weight))])


@dataclass
class FPModel:
    """A fitted FP-SVM as plain arrays: predicts without scikit-learn and saves without pickle.

    ``decision_function(X) > threshold`` means TP (keep the box).
    """

    mean: np.ndarray
    scale: np.ndarray
    support_vectors: np.ndarray
    dual_coef: np.ndarray
    intercept: float
    gamma: float
    threshold: float = 0.0
    feature_names: tuple[str, ...] = FEATURE_NAMES
    feature_config: FeatureConfig = field(default_factory=FeatureConfig)
    info: dict = field(default_factory=dict)

    @classmethod
    def from_pipeline(cls, pipe, threshold: float = 0.0, feature_names: Sequence[str] = FEATURE_NAMES,
                      feature_config: FeatureConfig | None = None, info: dict | None = None
                      ) -> FPModel:
        """Export a fitted ``StandardScaler`` + binary RBF ``SVC`` pipeline (classes ``[0, 1]``)."""
        scaler, svm = pipe.steps[0][1], pipe.steps[-1][1]
        if list(svm.classes_) != [0, 1]:
            raise ValueError(f"expected binary classes [0, 1], got {list(svm.classes_)}")
        if svm.kernel != "rbf":
            raise ValueError("only the RBF kernel is exported")
        return cls(mean=np.asarray(scaler.mean_, dtype=np.float64).copy(),
                   scale=np.asarray(scaler.scale_, dtype=np.float64).copy(),
                   support_vectors=np.asarray(svm.support_vectors_, dtype=np.float64).copy(),
                   dual_coef=np.asarray(svm.dual_coef_, dtype=np.float64).reshape(-1).copy(),
                   intercept=float(np.asarray(svm.intercept_).reshape(-1)[0]),
                   gamma=float(svm._gamma), threshold=float(threshold),
                   feature_names=tuple(feature_names), feature_config=feature_config or FeatureConfig(),
                   info=dict(info or {}))

    @property
    def uses_support(self) -> bool:
        """Whether the model needs the detection-support feature (i.e. input detections)."""
        return "support" in self.feature_names

    @property
    def uses_track(self) -> bool:
        """Whether the model needs the track context (track ids and output scores of the boxes)."""
        return bool(self.feature_config.track)

    def features(self, frames, boxes, det_frames=None, det_boxes=None, det_scores=None,
                 ids=None, scores=None, context=None) -> np.ndarray:
        """Context features of output boxes, computed with the configuration the model was trained on
        (``ids`` / ``scores``: the boxes' track ids and output scores, for models with track features;
        ``context``: the sequence's :class:`~trackkit.fusion.features.SequenceContext` when the boxes are
        a block of whole frames of it, see :func:`~trackkit.fusion.features.context_features`)."""
        if self.uses_support and (det_frames is None or det_boxes is None):
            raise InputError("this FP model was trained with the detection-support feature: "
                             "pass the tracker's input detections", field="dets")
        if self.uses_track and (ids is None or (scores is None and context is None)):
            raise InputError("this FP model was trained with the track features: pass the track ids "
                             "and output scores of the boxes", field="ids")
        if not self.uses_support:
            det_frames = det_boxes = None
        return context_features(frames, boxes, det_frames, det_boxes, self.feature_config,
                                det_scores if self.uses_support else None, ids, scores, context=context)

    def decision_function(self, X) -> np.ndarray:
        """RBF-SVM decision value per row (positive side = TP), evaluated in chunks of rows."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.mean.shape[0]:
            raise InputError(f"expected (N, {self.mean.shape[0]}) features {list(self.feature_names)}, "
                             f"got {X.shape}", field="features")
        sv = self.support_vectors
        sv_sq = (sv ** 2).sum(axis=1)
        out = np.empty(X.shape[0])
        for s in range(0, X.shape[0], _CHUNK):  # scaled per chunk: no (N, F) temporaries
            zc = (X[s:s + _CHUNK] - self.mean) / self.scale
            d2 = (zc ** 2).sum(axis=1)[:, None] + sv_sq[None, :] - 2.0 * zc @ sv.T
            np.maximum(d2, 0.0, out=d2)
            out[s:s + _CHUNK] = np.exp(-self.gamma * d2) @ self.dual_coef + self.intercept
        return out

    def decision_stream(self) -> DecisionStream:
        """A :class:`DecisionStream` of this model (decision values of rows given a block at a time)."""
        return DecisionStream(self)

    def at_tp_loss(self, tp_loss: float) -> FPModel:
        """A copy whose threshold loses ``tp_loss`` of the training TPs, from the calibration table
        stored at training (``info["tp_loss_table"]``, out-of-fold when groups were given)."""
        table = self.info.get("tp_loss_table")
        if not table:
            raise InputError("this model has no TP-loss calibration table (train with max_tp_loss)",
                             field="tp_loss")
        q, thr = np.asarray(table["quantiles"]), np.asarray(table["thresholds"])
        out = FPModel(**{**self.__dict__, "info": dict(self.info)})
        out.threshold = float(np.interp(tp_loss, q, thr))
        return out

    def keep(self, X) -> np.ndarray:
        """Boolean mask of rows classified TP (decision value above the threshold)."""
        return self.decision_function(X) > self.threshold

    # ---- persistence (no pickle) ---------------------------------------------------------------
    def header(self) -> dict:
        return {"format": "trackkit-fp-svm", "version": FORMAT_VERSION,
                "feature_names": list(self.feature_names),
                "feature_config": asdict(self.feature_config),
                "intercept": self.intercept, "gamma": self.gamma, "threshold": self.threshold,
                "info": self.info}

    def save(self, path: str | Path) -> Path:
        """Write the model to ``path`` (``.npz``, atomically). Returns the path written."""
        path = Path(path)
        with atomic_write(path, "wb") as fh:
            np.savez(fh, mean=self.mean, scale=self.scale, support_vectors=self.support_vectors,
                     dual_coef=self.dual_coef, header=np.array(json.dumps(self.header())))
        return path

    @classmethod
    def load(cls, path: str | Path) -> FPModel:
        """Read a model written by :meth:`save` (``allow_pickle=False``: loading runs no code).

        Everything is validated before use, each error an :class:`InputError` naming the file and
        the array or header key: array sizes from their ``.npy`` headers (before decompression:
        at most :data:`MAX_FEATURES` features, :data:`MAX_SUPPORT_VECTORS` support vectors,
        :data:`MAX_MODEL_VALUES` values), shapes, numeric dtypes, finite values, ``scale > 0``,
        ``gamma > 0``, the header's keys and types, and feature names that match its feature config.
        """
        path = Path(path)
        shapes = npz_shapes(path, _ARRAYS, "FP-SVM model",
                            max_bytes=8 * (MAX_MODEL_VALUES + 2 * MAX_FEATURES + MAX_SUPPORT_VECTORS)
                            + 4 * MAX_HEADER_CHARS)
        n_feat_arr = shapes["mean"][0] if len(shapes["mean"]) == 1 else -1
        for name, limit in (("mean", MAX_FEATURES), ("scale", MAX_FEATURES), ("dual_coef", MAX_SUPPORT_VECTORS)):
            if len(shapes[name]) != 1 or shapes[name][0] > limit:
                raise InputError(f"expected a vector of at most {limit:,} values, got shape {shapes[name]}",
                                 path=path, field=name)
        sv_shape = shapes["support_vectors"]
        if (len(sv_shape) != 2 or sv_shape[0] > MAX_SUPPORT_VECTORS or sv_shape[1] != n_feat_arr
                or sv_shape[0] * sv_shape[1] > MAX_MODEL_VALUES):
            raise InputError(f"expected (N <= {MAX_SUPPORT_VECTORS:,}, {n_feat_arr}) support vectors of at most "
                             f"{MAX_MODEL_VALUES:,} values, got shape {sv_shape}", path=path, field="support_vectors")
        if shapes["header"] != ():
            raise InputError(f"expected one JSON string, got shape {shapes['header']}", path=path, field="header")
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in _ARRAYS}
        except (KeyError, ValueError, OSError, EOFError) as exc:
            raise InputError(f"not a trackkit FP-SVM model file ({exc})", path=path) from None
        head = _read_header(arrays["header"], path)
        names = head["feature_names"]
        try:
            fcfg = FeatureConfig(**head["feature_config"])
        except TypeError as exc:
            raise InputError(f"bad feature config ({exc})", path=path, field="header.feature_config") from None
        except InputError as exc:
            raise InputError(exc.message, path=path, field=f"header.feature_config.{exc.field}") from None
        expected = _feature_names(fcfg, with_dets="support" in names)
        if tuple(names) != expected:
            raise InputError(f"feature names {names} do not match the feature config (expected "
                             f"{list(expected)})", path=path, field="header.feature_names")
        out = {}
        for k in _ARRAYS[:4]:
            a = arrays[k]
            if a.dtype.kind not in "fiu":
                raise InputError(f"expected numbers, got dtype {a.dtype}", path=path, field=k)
            a = a.astype(np.float64)
            if not np.isfinite(a).all():
                raise InputError("non-finite value (NaN or inf)", path=path, field=k)
            out[k] = a
        if out["mean"].shape != (len(names),) or out["dual_coef"].shape != (sv_shape[0],):
            raise InputError(f"{len(names)} feature names, mean {out['mean'].shape}, {sv_shape[0]} support "
                             f"vectors but dual_coef {out['dual_coef'].shape}", path=path, field="shapes")
        if not (out["scale"] > 0).all():
            raise InputError("scale must be > 0 (a zero scale divides by zero)", path=path, field="scale")
        return cls(mean=out["mean"], scale=out["scale"], support_vectors=out["support_vectors"],
                   dual_coef=out["dual_coef"], intercept=head["intercept"], gamma=head["gamma"],
                   threshold=head["threshold"], feature_names=tuple(names), feature_config=fcfg,
                   info=head["info"])


class DecisionStream:
    """:meth:`FPModel.keep` of a sequence's rows fed a block at a time, bit-identical to one call on all rows.

    The BLAS products of :meth:`FPModel.decision_function` may round differently for a different number of
    rows in a chunk (measured: ~6e-15 apart), so values of blocks cut anywhere else could put a box on the
    other side of the threshold. Rows are therefore buffered and evaluated on exactly the chunks of one call
    (rows ``[4096 j, 4096 (j + 1))`` of the sequence, then the rest at :meth:`finish`): at most one chunk of
    features is held.
    """

    def __init__(self, model: FPModel) -> None:
        self.model = model
        self._pending: list[np.ndarray] = []
        self._n_pending = 0

    def push(self, X) -> list[np.ndarray]:
        """Add the next rows' features ``(n, F)``; the keep masks of every chunk they complete, in row order."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.model.mean.shape[0]:
            raise InputError(f"expected (N, {self.model.mean.shape[0]}) features, got {X.shape}", field="features")
        out = []
        while X.shape[0]:
            take = min(_CHUNK - self._n_pending, X.shape[0])
            self._pending.append(X[:take])
            self._n_pending += take
            X = X[take:]
            if self._n_pending == _CHUNK:
                out.append(self._decide())
        return out

    def finish(self) -> list[np.ndarray]:
        """The keep mask of the last, partial chunk (if any rows are pending)."""
        return [self._decide()] if self._n_pending else []

    def _decide(self) -> np.ndarray:
        chunk = np.concatenate(self._pending) if len(self._pending) > 1 else self._pending[0]
        self._pending, self._n_pending = [], 0
        return self.model.keep(chunk)


def _read_header(arr: np.ndarray, path: Path) -> dict:
    """The JSON header with every key the loader uses present, typed and finite (InputError naming it)."""
    if arr.dtype.kind != "U" or arr.size != 1 or len(str(arr)) > MAX_HEADER_CHARS:
        raise InputError(f"expected one JSON string of at most {MAX_HEADER_CHARS:,} characters", path=path,
                         field="header")
    try:
        head = json.loads(str(arr))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise InputError(f"bad model header ({exc})", path=path, field="header") from None
    if not isinstance(head, dict):
        raise InputError(f"expected a JSON object, got {type(head).__name__}", path=path, field="header")
    if head.get("format") != "trackkit-fp-svm":
        raise InputError("not a trackkit FP-SVM model file", path=path, field="header.format")
    version = head.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise InputError(f"expected an integer, got {version!r}", path=path, field="header.version")
    if version > FORMAT_VERSION:
        raise InputError(f"model format version {version} is newer than this trackkit reads ({FORMAT_VERSION})",
                         path=path, field="header.version")
    for key in ("feature_names", "feature_config", "intercept", "gamma", "threshold"):
        if key not in head:
            raise InputError("missing key", path=path, field=f"header.{key}")
    names = head["feature_names"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise InputError(f"expected a list of feature names, got {names!r}", path=path, field="header.feature_names")
    if not isinstance(head["feature_config"], dict):
        raise InputError(f"expected an object, got {head['feature_config']!r}", path=path,
                         field="header.feature_config")
    info = head.get("info", {})
    if not isinstance(info, dict):
        raise InputError(f"expected an object, got {info!r}", path=path, field="header.info")
    out = {"feature_names": names, "feature_config": head["feature_config"], "info": dict(info)}
    for key, lo, lo_open in (("intercept", -1e12, False), ("gamma", 0.0, True), ("threshold", -1e12, False)):
        v = head[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"expected a number, got {v!r}", path=path, field=f"header.{key}")
        try:
            check_range(v, f"header.{key}", lo, 1e12, lo_open=lo_open)
        except InputError as exc:
            raise InputError(exc.message, path=path, field=exc.field) from None
        out[key] = float(v)
    return out


def _subsample(y: np.ndarray, limit: int, seed: int) -> np.ndarray:
    """Stratified subsample of row indices keeping the class ratio (all rows when small enough)."""
    n = y.shape[0]
    if n <= limit:
        return np.arange(n)
    rng = np.random.default_rng(seed)
    picked = []
    for cls in np.unique(y):
        idx = np.nonzero(y == cls)[0]
        k = max(1, round(limit * idx.size / n))
        picked.append(rng.choice(idx, size=min(k, idx.size), replace=False))
    return np.sort(np.concatenate(picked))


def _fit(X: np.ndarray, y: np.ndarray, config: FPConfig, feature_names, threshold: float) -> FPModel:
    sel = _subsample(y, config.max_train, config.seed)
    pipe = make_pipeline(config)
    pipe.fit(X[sel], y[sel])
    model = FPModel.from_pipeline(pipe, threshold=threshold, feature_names=feature_names,
                                  feature_config=config.features)
    model.info["n_fit"] = int(sel.size)
    return model


def _weighted_quantiles(values: np.ndarray, q, weights: np.ndarray | None = None):
    """Quantiles of ``values`` (``np.quantile``); with ``weights``, of the weighted empirical
    distribution: each value sits at the mid-point of its share of the total weight, linear in between,
    clamped at the ends (for equal weights this is ``np.quantile(..., method="hazen")``)."""
    if weights is None:
        return np.quantile(values, q)
    order = np.argsort(values, kind="stable")
    v, w = values[order], weights[order].astype(np.float64)
    cw = np.cumsum(w)
    return np.interp(q, (cw - w / 2.0) / cw[-1], v)


def _out_of_fold_tp_decisions(X, y, groups, config: FPConfig, feature_names
                              ) -> tuple[np.ndarray, np.ndarray] | None:
    """Decision values of the training TPs from models fitted without their sequence (grouped k-fold),
    with the group of each value."""
    uniq = np.unique(groups)
    k = min(config.calibrate_folds, uniq.size)
    if k < 2:
        return None
    fold = np.searchsorted(uniq, groups) % k  # the i-th sequence in sorted order goes to fold i % k
    out, grp = [], []
    for f in range(k):
        tr, te = fold != f, (fold == f) & (y == 1)
        if not te.any() or (y[tr] == 1).sum() == 0 or (y[tr] == 0).sum() == 0:
            continue
        out.append(_fit(X[tr], y[tr], config, feature_names, 0.0).decision_function(X[te]))
        grp.append(groups[te])
    return (np.concatenate(out), np.concatenate(grp)) if out else None


def train_fp_classifier(X, y, config: FPConfig = FPConfig(),
                        feature_names: Sequence[str] | None = None, info: dict | None = None,
                        groups=None) -> FPModel:
    """Fit the FP-SVM on features ``X`` ``(N, F)`` and labels ``y`` (1 TP, 0 FP, -1 ignored).

    ``groups`` (optional, ``(N,)``): the sequence of each row, used by the ``max_tp_loss``
    calibration. Raises :class:`InputError` when the training set lacks one of the two classes.
    """
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y).astype(np.int64, copy=False).reshape(-1)
    if X.ndim != 2 or X.shape[0] != y.shape[0]:
        raise InputError(f"{X.shape} features for {y.shape[0]} labels", field="features")
    if feature_names is None:
        feature_names = _feature_names(config.features, with_dets=X.shape[1] != 3)
    feature_names = tuple(feature_names)
    if len(feature_names) != X.shape[1]:
        raise InputError(f"{X.shape[1]} feature columns for names {list(feature_names)}", field="features")
    valid = y >= 0
    all_valid = bool(valid.all())
    if not all_valid:  # no (N, F) copy when every row is labelled
        X, y = X[valid], y[valid]
    if groups is not None:
        groups = np.asarray(groups).reshape(-1)
        if groups.shape[0] != valid.shape[0]:
            raise InputError(f"{groups.shape[0]} groups for {valid.shape[0]} rows", field="groups")
        groups = groups if all_valid else groups[valid]
    n_tp, n_fp = int((y == 1).sum()), int((y == 0).sum())
    if n_tp == 0 or n_fp == 0:
        raise InputError(f"training needs both TP and FP boxes (got {n_tp} TP, {n_fp} FP)", field="labels")
    model = _fit(X, y, config, feature_names, config.threshold)
    calibration = None
    if config.max_tp_loss is not None:
        if config.tp_loss_weight not in ("box", "sequence"):
            raise InputError(f"tp_loss_weight must be 'box' or 'sequence', got {config.tp_loss_weight!r}",
                             field="tp_loss_weight")
        if config.tp_loss_weight == "sequence" and groups is None:
            raise InputError("tp_loss_weight='sequence' needs the sequence of each row (groups)", field="groups")
        dec = dec_groups = None
        if groups is not None and config.calibrate_folds >= 2:
            oof = _out_of_fold_tp_decisions(X, y, groups, config, feature_names)
            if oof is not None:
                dec, dec_groups = oof
                calibration = f"grouped {min(config.calibrate_folds, np.unique(groups).size)}-fold"
        if dec is None:
            dec = model.decision_function(X[y == 1])
            dec_groups = None if groups is None else groups[y == 1]
            calibration = "in-sample"
        weights = None
        if config.tp_loss_weight == "sequence":
            _, inv, counts = np.unique(dec_groups, return_inverse=True, return_counts=True)
            weights = 1.0 / counts[inv]
            calibration += ", sequence-weighted"
        model.threshold = float(_weighted_quantiles(dec, config.max_tp_loss, weights))
        quantiles = np.round(np.arange(0.0, 0.501, 0.01), 2)
        table = {"quantiles": quantiles.tolist(),
                 "thresholds": np.asarray(_weighted_quantiles(dec, quantiles, weights)).tolist()}
    dec_all = model.decision_function(X)
    dropped = dec_all <= model.threshold
    model.info = {"n_tp": n_tp, "n_fp": n_fp, "n_fit": model.info["n_fit"], "C": config.C,
                  "calibration": calibration, "threshold": model.threshold,
                  "tp_loss_table": table if config.max_tp_loss is not None else None,
                  "gamma_param": config.gamma, "class_weight": config.class_weight,
                  "max_tp_loss": config.max_tp_loss, "tp_loss_weight": config.tp_loss_weight,
                  "train_fp_removed_pct": 100.0 * float(dropped[y == 0].mean()),
                  "train_tp_lost_pct": 100.0 * float(dropped[y == 1].mean()), **(info or {})}
    return model


def leave_one_sequence_out(sequences: Sequence[str]) -> Iterator[tuple[str, list[str]]]:
    """Yield ``(held_out, training_sequences)`` for each sequence (seed ``003`` §5 cross-validation)."""
    seqs = list(sequences)
    for s in seqs:
        yield s, [t for t in seqs if t != s]


def loso_cross_validate(features: Mapping[str, np.ndarray], labels: Mapping[str, np.ndarray],
                        config: FPConfig = FPConfig(), feature_names: Sequence[str] | None = None
                        ) -> dict[str, dict]:
    """Leave-one-sequence-out evaluation of the FP-SVM of one tracker.

    Args:
        features: sequence -> ``(N_s, F)`` context features of the tracker's output boxes.
        labels: sequence -> ``(N_s,)`` 1 TP / 0 FP / -1 ignored.

    Returns:
        sequence -> ``{"keep": bool (N_s,), "decision": (N_s,), "fp_removed_pct", "tp_lost_pct",
        "n_tp", "n_fp", "model": FPModel}`` where the model was trained on the other sequences only.
    """
    out: dict[str, dict] = {}
    for held, train in leave_one_sequence_out(list(features)):
        X = np.concatenate([np.asarray(features[s], dtype=np.float64) for s in train])
        y = np.concatenate([np.asarray(labels[s]) for s in train])
        groups = np.concatenate([np.full(len(labels[s]), i) for i, s in enumerate(train)])
        model = train_fp_classifier(X, y, config, feature_names, info={"trained_on": train}, groups=groups)
        dec = model.decision_function(features[held])
        keep = dec > model.threshold
        lab = np.asarray(labels[held])
        n_tp, n_fp = int((lab == 1).sum()), int((lab == 0).sum())
        out[held] = {"keep": keep, "decision": dec, "model": model, "n_tp": n_tp, "n_fp": n_fp,
                     "fp_removed_pct": 100.0 * float((~keep[lab == 0]).sum()) / max(n_fp, 1),
                     "tp_lost_pct": 100.0 * float((~keep[lab == 1]).sum()) / max(n_tp, 1)}
    return out
