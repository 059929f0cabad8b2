"""Step 5 of the anti-shake refinement: a 3-layer MLP that picks the target among the M proposals
(``001_f8dfbac51ce42990.txt`` §III-D, "we utilize a 3-layer MLP to select the highest-score one").

Training uses scikit-learn's ``MLPClassifier`` (input -> 2 hidden ReLU layers -> logistic output:
three weight layers) on standardised features. Prediction and persistence do not: like
:class:`trackkit.fusion.classifier.FPModel` the fitted network is kept as plain arrays
(``mean``, ``scale``, ``coefs_[k]``, ``intercepts_[k]``) and the forward pass is rebuilt in NumPy,
so scores are identical before and after :meth:`ProposalSelector.save` / :meth:`ProposalSelector.load`
(``.npz`` read with ``allow_pickle=False``: loading runs no code; a file carrying a pickled
object array is refused with :class:`~trackkit.errors.InputError`).
"""
from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..errors import InputError

__all__ = ["FEATURE_NAMES", "ProposalSelector", "label_proposals", "selector_training_data"]

FORMAT = "trackkit-sot-selector"
FORMAT_VERSION = 1

# the per-candidate features SingleObjectTracker3D computes (see tracker._features)
FEATURE_NAMES: tuple[str, ...] = (
    "score_prob",      # candidate score as a probability (sigmoid of a logit)
    "motion_dist",     # centre distance to the Kalman prediction (m)
    "last_dist",       # centre distance to the last located centre (m)
    "size_dl",         # |log(l / l_template)|
    "size_dw",
    "size_dh",
    "yaw_diff",        # |yaw - yaw_template| folded to [0, pi/2] (rad; heading is ambiguous by pi)
    "response",        # the tracker's combined response
    "response_gap",    # response - best response of the other candidates
    "search_n",        # expansion index n (0 while tracking)
)


@dataclass
class ProposalSelector:
    """A fitted 3-layer MLP as arrays; ``score`` gives P(candidate is the target)."""

    mean: np.ndarray
    scale: np.ndarray
    coefs: list[np.ndarray]
    intercepts: list[np.ndarray]
    feature_names: tuple[str, ...] = FEATURE_NAMES
    info: dict = field(default_factory=dict)

    @classmethod
    def fit(cls, features: np.ndarray, labels: np.ndarray, hidden: Sequence[int] = (32, 16),
            alpha: float = 1e-3, max_iter: int = 500, seed: int = 0,
            feature_names: Sequence[str] = FEATURE_NAMES, **kw) -> ProposalSelector:
        """Fit ``MLPClassifier(hidden_layer_sizes=hidden)`` on standardised ``features (N, F)``,
        ``labels (N,)`` in {0, 1}; extra ``kw`` go to the classifier."""
        from sklearn.neural_network import MLPClassifier

        X = np.asarray(features, dtype=np.float64)
        y = np.asarray(labels).astype(np.int64).reshape(-1)
        if X.ndim != 2 or X.shape[0] != y.shape[0] or X.shape[0] == 0:
            raise InputError(f"features {X.shape} and labels {y.shape} must be (N, F) and (N,), N > 0",
                             field="features")
        if not np.isfinite(X).all():
            raise InputError("non-finite feature value", field="features")
        if set(np.unique(y).tolist()) != {0, 1}:
            raise InputError("labels must contain both classes 0 and 1", field="labels")
        if len(hidden) != 2:
            raise InputError(f"a 3-layer MLP has 2 hidden layers, got {tuple(hidden)}", field="hidden")
        mean = X.mean(axis=0)
        scale = X.std(axis=0)
        scale[scale < 1e-12] = 1.0
        clf = MLPClassifier(hidden_layer_sizes=tuple(int(h) for h in hidden), activation="relu", alpha=alpha,
                            max_iter=max_iter, random_state=seed, **kw)
        clf.fit((X - mean) / scale, y)
        names = tuple(feature_names) if len(feature_names) == X.shape[1] else tuple(
            f"f{k}" for k in range(X.shape[1]))
        return cls(mean=mean, scale=scale, coefs=[np.asarray(c, np.float64) for c in clf.coefs_],
                   intercepts=[np.asarray(b, np.float64) for b in clf.intercepts_], feature_names=names,
                   info={"n_train": int(X.shape[0]), "n_positive": int(y.sum()), "hidden": list(hidden),
                         "alpha": alpha, "train_loss": float(clf.loss_)})

    def decision_function(self, features: np.ndarray) -> np.ndarray:
        """Output-layer logits ``(N,)`` (ReLU hidden layers, as ``MLPClassifier``)."""
        a = (np.asarray(features, dtype=np.float64).reshape(-1, self.mean.shape[0]) - self.mean) / self.scale
        last = len(self.coefs) - 1
        for k, (w, b) in enumerate(zip(self.coefs, self.intercepts)):
            a = a @ w + b
            if k < last:
                np.maximum(a, 0.0, out=a)
        return a[:, 0]

    def score(self, features: np.ndarray) -> np.ndarray:
        """P(target) ``(N,)`` of candidate ``features (N, F)`` (``predict_proba[:, 1]``)."""
        z = self.decision_function(features)
        return 1.0 / (1.0 + np.exp(-z))

    __call__ = score

    def header(self) -> dict:
        return {"format": FORMAT, "version": FORMAT_VERSION, "n_layers": len(self.coefs),
                "feature_names": list(self.feature_names), "info": self.info}

    def save(self, path: str | Path) -> Path:
        """Write the network to ``path`` (``.npz``, atomically, no pickled objects). Returns the path."""
        path = Path(path)
        arrays = {"mean": self.mean, "scale": self.scale, "header": np.array(json.dumps(self.header()))}
        for k, (w, b) in enumerate(zip(self.coefs, self.intercepts)):
            arrays[f"coef_{k}"] = w
            arrays[f"intercept_{k}"] = b
        with atomic_write(path, "wb") as fh:
            np.savez(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> ProposalSelector:
        """Read a file written by :meth:`save` (``allow_pickle=False``: loading runs no code; array
        sizes checked from their headers before decompression, values finite, scale > 0)."""
        from ..io.npz import npz_shapes

        path = Path(path)
        npz_shapes(path, ("mean", "scale", "header"), "SOT selector")
        try:
            with np.load(path, allow_pickle=False) as z:
                head = json.loads(str(z["header"]))
                if not isinstance(head, dict) or head.get("format") != FORMAT:
                    raise InputError("not a trackkit SOT selector file", path=path, field="format")
                if int(head.get("version", -1)) > FORMAT_VERSION:
                    raise InputError(f"selector format version {head.get('version')} is newer than this "
                                     f"trackkit reads ({FORMAT_VERSION})", path=path, field="version")
                n_layers = int(head["n_layers"])
                mean, scale = z["mean"].astype(np.float64), z["scale"].astype(np.float64)
                coefs = [z[f"coef_{k}"].astype(np.float64) for k in range(n_layers)]
                intercepts = [z[f"intercept_{k}"].astype(np.float64) for k in range(n_layers)]
        except FileNotFoundError:
            raise
        except InputError:
            raise
        except (KeyError, ValueError, OSError, TypeError, json.JSONDecodeError) as exc:
            raise InputError(f"not a trackkit SOT selector file ({exc})", path=path) from None
        nf = len(head["feature_names"])
        shapes_ok = mean.shape == (nf,) and scale.shape == (nf,) and n_layers >= 1
        prev = nf
        for w, b in zip(coefs, intercepts):
            shapes_ok &= w.ndim == 2 and w.shape[0] == prev and b.shape == (w.shape[1],)
            prev = w.shape[1] if w.ndim == 2 else -1
        if not shapes_ok or prev != 1:
            raise InputError("inconsistent array shapes in selector file", path=path)
        for name, arr in [("mean", mean), ("scale", scale)] + [(f"coef_{k}", w) for k, w in enumerate(coefs)] \
                + [(f"intercept_{k}", b) for k, b in enumerate(intercepts)]:
            if not np.isfinite(arr).all():
                raise InputError("non-finite value (NaN or inf)", path=path, field=name)
        if not (scale > 0).all():
            raise InputError("scale must be > 0", path=path, field="scale")
        return cls(mean=mean, scale=scale, coefs=coefs, intercepts=intercepts,
                   feature_names=tuple(head["feature_names"]), info=dict(head.get("info", {})))


def label_proposals(boxes: np.ndarray, gt_box: np.ndarray, max_dist: float = 0.5, frame: str = "camera") -> np.ndarray:
    """Training labels of one frame's proposals: 1 for the one nearest the ground truth when its
    centre is within ``max_dist`` m, else 0."""
    from .refine import box_centres

    y = np.zeros(len(boxes), np.int64)
    if len(boxes):
        d = np.linalg.norm(box_centres(boxes, frame) - box_centres(gt_box, frame)[0], axis=1)
        k = int(np.argmin(d))
        if d[k] <= max_dist:
            y[k] = 1
    return y


def proposal_examples(items, config_for, max_dist: float = 0.5) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Features and labels of every frame with two or more proposals, from running the tracker (no
    selector) over ``items`` = ``(tracklet, gt (T, 7), candidates per frame)``; ``config_for(class)``
    gives the tracker's config. The lists hold one ``(M, F)`` / ``(M,)`` block per frame."""
    from .tracker import SingleObjectTracker3D

    Xs, ys = [], []
    for tl, gt, cands in items:
        cfg = config_for(tl.class_name)
        trk = SingleObjectTracker3D(cfg)
        trk.record_features = True
        trk.init(gt[0], int(tl.frames[0]))
        pos = {int(f): k for k, f in enumerate(tl.frames.tolist())}
        for k in range(1, len(tl)):
            trk.update(cands[k], int(tl.frames[k]))
        for f, feats, boxes in trk.feature_log:
            if len(boxes) < 2:
                continue
            Xs.append(feats)
            ys.append(label_proposals(boxes, gt[pos[f]], max_dist, cfg.frame))
    return Xs, ys


def selector_training_data(root, seqs, classes, config=None, shakes: Sequence[str] = ("none", "strong"),
                           seed: int = 0, max_dist: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """``(features (N, F), labels (N,))`` from running the tracker (no selector) on the ground-truth
    tracklets of ``seqs`` under each shake level: every frame's eligible proposals (the refinement's
    M proposals, and the candidates above Omega while tracking) with :func:`label_proposals`.
    Only frames with at least two proposals are kept (one proposal needs no choice)."""
    from dataclasses import replace

    from .run import iter_kitti_tracklets
    from .tracker import SOTConfig

    def config_for(class_name: str):
        return SOTConfig.kitti(class_name) if config is None else replace(config, class_name=class_name)

    Xs, ys = [], []
    for shake in shakes:
        x, y = proposal_examples(iter_kitti_tracklets(root, seqs, classes, shake, seed), config_for, max_dist)
        Xs += x
        ys += y
    if not Xs:
        raise InputError("no training frames with two or more proposals", field="seqs")
    return np.concatenate(Xs), np.concatenate(ys)
