"""Prior-conditioned track/detection affinity (seed ``/work/shared/seeds/000_cfec5edbbe82154e.txt`` §III-B, eqs. 6-8).

The seed encodes, per detection ``i`` and track ``j``, a *motion prior* ``m_ij = phi(|c_i - c_hat_j|)``
with ``c_hat_j = c_j + dt * v_j`` (the velocity-propagated track centre) and an *appearance
interaction* ``a_ij = o_i * u_j`` (eq. 6), sums them (eq. 7), maps the result to a scalar logit with a
light head ``g`` and normalises each detection's row with a softmax (eq. 8) before Hungarian
assignment. Its classical, tracking-by-detection form here, on the sparse admissible pairs of the
base 3D tracker (so every mode keeps the base tracker's spatial gate):

* **motion features** (:data:`MOTION_FEATURES`): ``phi(d)`` = ``d / motion_scale`` and Gaussian radial
  basis functions of ``d / motion_scale`` at :data:`RBF_CENTRES` (a fixed distance encoder instead of
  the learned one), where ``d`` is the ground-plane distance between the detection and the
  Kalman-predicted track centre (the CV prediction is exactly ``c_j + dt * v_j``); the pair's 3D GIoU
  (geometric consistency); and, when the detection carries a prior velocity, ``|v_i - v_j|``.
* **appearance features** (:data:`APPEARANCE_FEATURES`): with ``Detections.embeddings`` on both
  sides, ``sum(o_i * u_j)`` of the unit embeddings (eq. 6's interaction read by an equal-weight
  projection, which keeps the head independent of the embedding width). Without embeddings a
  descriptor from box attributes and prior agreement: the summed absolute log size ratio, the
  axial yaw disagreement ``1 - |cos dyaw|``, whether the detection's prior carries the same /
  another source id as the prior that last updated the track (the external source's identity is
  the strongest "appearance" an object list has), the detection's prior similarity, a
  prior-only-candidate flag and ``tanh`` of the detection score.
* modes: ``motion`` uses only the motion features, ``appearance`` only the appearance ones,
  ``unified`` both (eq. 7's sum: a linear head on concatenated features equals a head on their sum
  in a shared space).

The head is a logistic regression (:class:`AssociationHead`; :func:`fit_head` uses scikit-learn),
stored pickle-free (``.npz`` with a JSON header, ``allow_pickle=False``). :func:`default_head` has
hand-set coefficients so the tracker works without a fitted file. :func:`row_softmax` adds a
"no track" column of logit ``null_logit`` (0: the logistic decision boundary), so a lone
candidate pair gets ``sigmoid(logit)`` rather than 1.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..errors import InputError

__all__ = ["APPEARANCE_FEATURES", "FEATURES", "MODES", "MOTION_FEATURES", "RBF_CENTRES", "AssociationHead",
           "PairInputs", "aligned_giou_pairs", "box_pair_logits", "default_head", "fit_head", "pair_features", "pair_logits",
           "row_softmax"]

MODES = ("motion", "appearance", "unified")
RBF_CENTRES = (0.0, 0.5, 1.0, 2.0, 4.0)
MOTION_FEATURES = ("dist", *(f"rbf{c:g}" for c in RBF_CENTRES), "giou", "dvel", "has_vel")
APPEARANCE_FEATURES = ("emb_cos", "has_emb", "dsize", "dyaw", "same_id", "other_id", "prior_sim", "prior_only",
                       "score")
FEATURES = MOTION_FEATURES + APPEARANCE_FEATURES
_RBF = np.asarray(RBF_CENTRES)
FORMAT = "trackkit-prior-assoc-head"
FORMAT_VERSION = 1


def _mode_mask(mode: str) -> np.ndarray:
    if mode not in MODES:
        raise InputError(f"unknown prior mode {mode!r}; choose from {', '.join(MODES)}", field="prior_mode")
    m = np.zeros(len(FEATURES), dtype=bool)
    if mode in ("motion", "unified"):
        m[:len(MOTION_FEATURES)] = True
    if mode in ("appearance", "unified"):
        m[len(MOTION_FEATURES):] = True
    return m


@dataclass
class PairInputs:
    """Everything :func:`pair_features` reads, for ``K`` pairs ``(track rows[k], det rows[k])``.

    Track-side arrays are indexed by track row, detection-side by detection row.
    ``track_centres``/``det_centres`` are ``(., 2)`` ground-plane centres (tracks: predicted);
    ``track_vel`` ``(T, 2)``; ``det_vel`` ``(N, 2)`` (NaN: no prior velocity); sizes ``(., 3)``;
    yaws; ``track_prior_id``/``det_prior_id`` (-1: none); ``det_prior_sim``, ``det_prior_only``,
    ``det_scores``; embeddings optional ``(., C)`` unit rows; ``giou`` ``(K,)`` of the pairs.
    ``det_vel`` (with ``track_vel``), ``det_prior_id``, ``det_prior_sim``, ``det_prior_only`` may be
    None when no detection has a prior (their features are then 0).
    """

    track_centres: np.ndarray
    track_vel: np.ndarray | None
    track_sizes: np.ndarray
    track_yaw: np.ndarray
    track_prior_id: np.ndarray | None
    det_centres: np.ndarray
    det_vel: np.ndarray | None
    det_sizes: np.ndarray
    det_yaw: np.ndarray
    det_prior_id: np.ndarray | None
    det_prior_sim: np.ndarray | None
    det_prior_only: np.ndarray | None
    det_scores: np.ndarray
    giou: np.ndarray
    track_emb: np.ndarray | None = None
    det_emb: np.ndarray | None = None


_SGN_CAMERA = np.array([[-1.0], [1.0]])  # (sgn, -sgn) of aligned_giou_pairs's rotation, camera frame
_SGN_LIDAR = np.array([[1.0], [-1.0]])


def aligned_giou_pairs(tracks: np.ndarray, dets: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                       frame: str = "camera") -> np.ndarray:
    """``(K,)`` closed-form GIoU of the pairs ``(tracks[rows], dets[cols])`` (``(., 7)`` boxes) with the
    detection box turned to the track's heading: the offset of the centres is expressed in the track's
    frame and both boxes are axis-aligned there (length along the heading, width across, the vertical
    extent from the bottom centre); the enclosing volume is the aligned bounding box. It ignores the yaw
    difference (the ``dyaw`` feature carries it) and costs a few array operations, where the exact
    rotated GIoU (:func:`trackkit.geometry.boxes3d.giou3d_pairs`) clips polygons: PC-Track uses it as
    the geometric-consistency feature when the base metric is not ``giou3d`` (no GIoU to reuse)."""
    if len(rows) == 0:
        return np.zeros(0)
    # field-major (7, K) gathers: contiguous rows (strided column views cost several times more per
    # operation at these sizes; the per-element operations, hence the bits, are those of the row-major form)
    t, d = tracks.T.take(rows, axis=1), dets.T.take(cols, axis=1)
    # the along / across pairs of operations run once on stacked (2, K) rows (the same per-element
    # operations: (+-1) * x is exact, so dx co + sgn dz si is P0 + sgn Q1, dz co - sgn dx si is P1 - sgn Q0)
    if frame == "camera":
        g = d[0:3:2] - t[0:3:2]  # dx, dz
        lo_t, hi_t, lo_d, hi_d = t[1] - t[5], t[1], d[1] - d[5], d[1]
        sgn = _SGN_CAMERA
    else:
        g = d[0:2] - t[0:2]
        lo_t, hi_t, lo_d, hi_d = t[2], t[2] + t[5], d[2], d[2] + d[5]
        sgn = _SGN_LIDAR
    q = g * np.sin(t[6])  # dx si, dz si
    g *= np.cos(t[6])  # dx co, dz co
    q = q[::-1]
    q *= sgn  # sgn dz si, -sgn dx si
    g += q
    c = np.abs(g, out=g)  # u, v: the centre offset along and across the track's heading
    ht, hd = 0.5 * t[3:5], 0.5 * d[3:5]
    hi = c + hd
    lo = c - hd
    # overlap and enclosing length of [-ht, ht] and [c - hd, c + hd] (c >= 0), along and across
    o = np.maximum(0.0, np.minimum(hi, ht) - np.maximum(lo, -ht))
    np.subtract(hd, c, out=lo)
    e = np.maximum(hi, ht)
    e += np.maximum(ht, lo)
    oh = np.maximum(0.0, np.minimum(hi_t, hi_d) - np.maximum(lo_t, lo_d))
    eh = np.maximum(hi_t, hi_d) - np.minimum(lo_t, lo_d)
    inter = o[0] * o[1] * oh
    union = t[3] * t[4] * t[5] + d[3] * d[4] * d[5] - inter
    enc = np.maximum(e[0] * e[1] * eh, 1e-12)
    union = np.maximum(union, 1e-12)
    return inter / union - (enc - union) / enc


def _columns(rows: np.ndarray, cols: np.ndarray, inp: PairInputs, motion_scale: float, on: list[bool]):
    """Yield ``(column or slice of FEATURES, values)`` for the features of the pairs that ``on`` asks for
    and that can be non-zero (a missing optional input means 0: no prior velocity, id, similarity)."""
    k = len(rows)
    nr = len(RBF_CENTRES)
    if any(on[:1 + nr]):
        dc = inp.det_centres[cols] - inp.track_centres[rows]
        d = np.sqrt(dc[:, 0] ** 2 + dc[:, 1] ** 2) / motion_scale
        yield 0, d
        if any(on[1:1 + nr]):
            yield slice(1, 1 + nr), np.exp(-2.0 * (d[:, None] - _RBF[None, :]) ** 2)
    o = 1 + nr
    if on[o]:
        yield o, inp.giou
    if (on[o + 1] or on[o + 2]) and inp.det_vel is not None:
        has_v = ~np.isnan(inp.det_vel[cols, 0])
        nv = np.count_nonzero(has_v)
        if nv == k:  # every pair has a prior velocity: no masking
            dd = inp.det_vel[cols] - inp.track_vel[rows]
            yield o + 1, np.sqrt(dd[:, 0] ** 2 + dd[:, 1] ** 2)
            yield o + 2, np.ones(k)
        elif nv:
            dd = inp.det_vel[cols[has_v]] - inp.track_vel[rows[has_v]]
            dv = np.zeros(k)
            dv[has_v] = np.sqrt(dd[:, 0] ** 2 + dd[:, 1] ** 2)
            yield o + 1, dv
            yield o + 2, has_v.astype(np.float64)
    a = len(MOTION_FEATURES)
    if (on[a] or on[a + 1]) and inp.track_emb is not None and inp.det_emb is not None:
        yield a, (inp.track_emb[rows] * inp.det_emb[cols]).sum(axis=1)
        yield a + 1, np.ones(k)
    if on[a + 2]:
        yield a + 2, np.abs(np.log(np.maximum(inp.det_sizes[cols], 1e-6) / np.maximum(inp.track_sizes[rows], 1e-6))
                            ).sum(axis=1)
    if on[a + 3]:
        yield a + 3, 1.0 - np.abs(np.cos(inp.det_yaw[cols] - inp.track_yaw[rows]))
    if (on[a + 4] or on[a + 5]) and inp.det_prior_id is not None:
        tp, dp = inp.track_prior_id[rows], inp.det_prior_id[cols]
        both = (tp >= 0) & (dp >= 0)
        yield a + 4, (both & (tp == dp)).astype(np.float64)
        yield a + 5, (both & (tp != dp)).astype(np.float64)
    if on[a + 6] and inp.det_prior_sim is not None:
        yield a + 6, inp.det_prior_sim[cols]
    if on[a + 7] and inp.det_prior_only is not None:
        yield a + 7, inp.det_prior_only[cols]
    if on[a + 8]:
        yield a + 8, np.tanh(inp.det_scores[cols] / 4.0)


def pair_features(rows: np.ndarray, cols: np.ndarray, inp: PairInputs, motion_scale: float = 1.0,
                  active: np.ndarray | None = None) -> np.ndarray:
    """``(K, len(FEATURES))`` features of the pairs (module docstring), NumPy over all pairs at once.

    ``active`` (bool over :data:`FEATURES`, default all): columns to compute; the others stay 0
    (a head's zero coefficients need no feature).
    """
    f = np.zeros((len(rows), len(FEATURES)))
    if len(rows) == 0:
        return f
    on = [True] * len(FEATURES) if active is None else np.asarray(active, dtype=bool).tolist()
    for col, v in _columns(rows, cols, inp, motion_scale, on):
        f[:, col] = v
    return f


def pair_logits(rows: np.ndarray, cols: np.ndarray, inp: PairInputs, head: AssociationHead,
                active: list[bool] | None = None) -> np.ndarray:
    """``head.logits(pair_features(...))`` from the head's active columns only, without the ``(K, F)``
    feature matrix (the tracker's per-frame path; the sum runs over the columns in feature order,
    so it can differ from the matrix product in the last bits). ``active``: ``head.active_list`` if
    the caller keeps it."""
    out = None
    coef = head.coef
    for col, v in _columns(rows, cols, inp, head.motion_scale, active if active is not None else head.active_list):
        term = v @ coef[col] if isinstance(col, slice) else coef[col] * v
        out = head.intercept + term if out is None else out + term  # intercept first: the order of a running sum
    return np.full(len(rows), head.intercept) if out is None else out


def box_pair_logits(rows: np.ndarray, cols: np.ndarray, tracks: np.ndarray, dets: np.ndarray, giou: np.ndarray | None,
                    head: AssociationHead, frame: str = "camera", *, track_vel: np.ndarray | None = None,
                    det_vel: np.ndarray | None = None, track_prior_id: np.ndarray | None = None,
                    det_prior_id: np.ndarray | None = None, det_prior_sim: np.ndarray | None = None,
                    det_prior_only: np.ndarray | None = None, det_scores: np.ndarray | None = None,
                    det_vel_weight: np.ndarray | None = None) -> np.ndarray:
    """:func:`pair_logits` of the :class:`PairInputs` built from ``(., 7)`` boxes (predicted ``tracks``,
    ``dets``; ground plane of ``frame``), bit for bit, with fewer NumPy calls: one row gather per side
    and one difference give the centre offset and the yaw difference, velocities without a prior
    (NaN rows of ``det_vel``) are zeroed by one ``where`` instead of masked gathers, and the terms of
    zero coefficients are not computed (adding ``0 * v`` leaves the running sum's bits unchanged).
    The tracker's per-frame path (PC-Track); no embeddings (their terms need :func:`pair_logits`).

    ``det_vel_weight`` (optional, ``(N,)``): a detection's velocity is used only where it is ``>= 0.5``
    (PC-Track passes the agreement factor of the paired prior), i.e. ``det_vel`` is read as
    ``where(det_vel_weight >= 0.5, det_vel, NaN)`` without building that array; the velocities of the
    rows it selects must be finite (a prior's are)."""
    k = len(rows)
    if k == 0:
        return np.zeros(0)
    c = head.coef.tolist()
    out = head.intercept
    a0, a1 = (0, 2) if frame == "camera" else (0, 1)
    # field-major (7, K) gathers: every operand below is a contiguous row (a strided column view costs
    # several times more per operation at these sizes; the per-element operations are the same)
    t = tracks.T.take(rows, axis=1)
    d = dets.T.take(cols, axis=1)
    diff = d - t
    nr = len(RBF_CENTRES)
    if any(c[:1 + nr]):
        dist = np.sqrt(diff[a0] ** 2 + diff[a1] ** 2)
        if head.motion_scale != 1.0:  # x / 1.0 is x
            dist = dist / head.motion_scale
        if c[0]:
            out = out + c[0] * dist
        if any(c[1:1 + nr]):
            out = out + np.exp(-2.0 * (dist[:, None] - _RBF[None, :]) ** 2) @ head.coef[1:1 + nr]
    o = 1 + nr
    if c[o] and giou is not None:
        out = out + c[o] * giou
    if (c[o + 1] or c[o + 2]) and det_vel is not None and track_vel is not None:
        dv = det_vel.T.take(cols, axis=1)
        # not NaN (with a weight: weight >= 0.5, the rows whose velocity is finite and used)
        has_v = dv[0] == dv[0] if det_vel_weight is None else det_vel_weight.take(cols) >= 0.5
        nv = np.count_nonzero(has_v)
        if nv:
            dv -= track_vel.T.take(rows, axis=1)
            if c[o + 1]:
                dv *= dv
                sp = np.sqrt(dv[0] + dv[1])
                out = out + c[o + 1] * (sp if nv == k else np.where(has_v, sp, 0.0))
            if c[o + 2]:
                out = out + c[o + 2] * has_v
    a = len(MOTION_FEATURES)
    if c[a + 2]:
        q = np.maximum(d[3:6], 1e-6)
        q /= np.maximum(t[3:6], 1e-6)
        np.log(q, out=q)
        np.abs(q, out=q)
        ds = q[0] + q[1]
        ds += q[2]  # (x0 + x1) + x2: .sum(axis=1)'s order over three columns
        out = out + c[a + 2] * ds
    if c[a + 3]:
        dy = np.cos(diff[6])
        np.abs(dy, out=dy)
        out = out + c[a + 3] * (1.0 - dy)
    if (c[a + 4] or c[a + 5]) and det_prior_id is not None and track_prior_id is not None:
        tp, dp = track_prior_id.take(rows), det_prior_id.take(cols)
        if c[a + 5]:
            both = (tp >= 0) & (dp >= 0)
            if c[a + 4]:
                out = out + c[a + 4] * (both & (tp == dp))
            out = out + c[a + 5] * (both & (tp != dp))
        else:  # same id: tp == dp >= 0 (then tp >= 0 too): the same booleans with two operations fewer
            same = tp == dp
            same &= dp >= 0
            out = out + c[a + 4] * same
    if c[a + 6] and det_prior_sim is not None:
        out = out + c[a + 6] * det_prior_sim.take(cols)
    if c[a + 7] and det_prior_only is not None:
        out = out + c[a + 7] * det_prior_only.take(cols)
    if c[a + 8] and det_scores is not None:
        out = out + c[a + 8] * np.tanh(det_scores.take(cols) / 4.0)
    return np.full(k, out) if isinstance(out, float) else out


@dataclass
class AssociationHead:
    """Linear logit ``g(f) = coef . (f * mask(mode)) + intercept`` over :data:`FEATURES` (eq. 7's ``g``)."""

    coef: np.ndarray
    intercept: float
    mode: str = "unified"
    motion_scale: float = 1.0
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.coef = np.asarray(self.coef, dtype=np.float64).reshape(-1)
        if self.coef.shape != (len(FEATURES),):
            raise InputError(f"expected {len(FEATURES)} coefficients, got {self.coef.shape}", field="coef")
        if not np.isfinite(self.coef).all() or not np.isfinite(self.intercept):
            raise InputError("non-finite coefficient", field="coef")
        self.coef = np.where(_mode_mask(self.mode), self.coef, 0.0)
        self.intercept = float(self.intercept)

    @property
    def active(self) -> np.ndarray:
        """Bool over :data:`FEATURES`: the columns with a non-zero coefficient."""
        return self.coef != 0

    @property
    def active_list(self) -> list[bool]:
        """:attr:`active` as a list of bools."""
        return (self.coef != 0).tolist()

    def logits(self, features: np.ndarray) -> np.ndarray:
        """``(K,)`` logits of ``(K, F)`` features."""
        return features @ self.coef + self.intercept

    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` (``coef`` array + JSON ``header``), atomically; no pickle."""
        path = Path(path)
        head = {"format": FORMAT, "version": FORMAT_VERSION, "features": list(FEATURES), "mode": self.mode,
                "intercept": self.intercept, "motion_scale": self.motion_scale, "info": self.info}
        with atomic_write(path, "wb") as fh:
            np.savez(fh, coef=self.coef, header=np.array(json.dumps(head)))
        return path

    @classmethod
    def load(cls, path: str | Path) -> AssociationHead:
        """Read a head written by :meth:`save` (``allow_pickle=False``; sizes checked before decompression)."""
        from ..io.npz import npz_shapes

        path = Path(path)
        npz_shapes(path, ("coef", "header"), "association head", max_bytes=10_000_000)
        try:
            with np.load(path, allow_pickle=False) as z:
                coef, header = z["coef"], str(z["header"])
        except FileNotFoundError:
            raise
        except (KeyError, ValueError, OSError) as exc:
            raise InputError(f"not a trackkit association head ({exc})", path=path) from None
        try:
            head = json.loads(header)
        except json.JSONDecodeError as exc:
            raise InputError(f"bad header ({exc})", path=path, field="header") from None
        if head.get("format") != FORMAT:
            raise InputError("not a trackkit association head", path=path, field="format")
        if int(head.get("version", -1)) > FORMAT_VERSION:
            raise InputError(f"format version {head.get('version')} is newer than this trackkit reads",
                             path=path, field="version")
        if list(head.get("features", [])) != list(FEATURES):
            raise InputError("feature list differs from this trackkit's", path=path, field="features")
        return cls(coef, head["intercept"], head["mode"], float(head.get("motion_scale", 1.0)), head.get("info", {}))


def default_head(mode: str = "unified", motion_scale: float = 1.0) -> AssociationHead:
    """Hand-set head (no fitting): logit ``~ 1.5 - 0.5 d/s + 4 GIoU - 0.5 |dv|`` (motion: dominated by the
    base tracker's own geometric affinity, so priors without information change little) and
    ``+3`` / ``-3`` for the same / another source id, ``-2`` per unit log size ratio, ``-1`` per unit
    axial yaw disagreement, ``+3 * emb_cos`` (appearance). Appearance-only keeps a positive
    intercept because its pairs are already inside the base tracker's spatial gate."""
    c = dict.fromkeys(FEATURES, 0.0)
    intercept = 0.0
    if mode in ("motion", "unified"):
        c.update(dist=-0.5, giou=4.0, dvel=-0.5)
        intercept += 1.5
    if mode in ("appearance", "unified"):
        c.update(emb_cos=3.0, has_emb=-1.5, dsize=-2.0, dyaw=-1.0, same_id=1.5)
        intercept += 0.0 if mode == "unified" else 1.5
    return AssociationHead(np.array([c[k] for k in FEATURES]), intercept, mode, motion_scale, {"source": "default"})


def fit_head(features: np.ndarray, labels: np.ndarray, mode: str = "unified", C: float = 1.0,
             motion_scale: float = 1.0, info: dict | None = None) -> AssociationHead:
    """Logistic regression (scikit-learn) of ``labels`` (1: same object) on the mode's features."""
    from sklearn.linear_model import LogisticRegression

    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(labels).astype(int).reshape(-1)
    if x.ndim != 2 or x.shape[1] != len(FEATURES) or len(x) != len(y):
        raise InputError(f"expected (K, {len(FEATURES)}) features and (K,) labels", field="features")
    if len(np.unique(y)) < 2:
        raise InputError("training pairs need both positive and negative labels", field="labels")
    mask = _mode_mask(mode)
    lr = LogisticRegression(C=C, max_iter=2000, class_weight="balanced")
    lr.fit(x[:, mask], y)
    coef = np.zeros(len(FEATURES))
    coef[mask] = lr.coef_[0]
    meta = {"source": "fit", "pairs": len(y), "positives": int(y.sum()), "C": C, **(info or {})}
    return AssociationHead(coef, float(lr.intercept_[0]), mode, motion_scale, meta)


def row_softmax(logits: np.ndarray, det_rows: np.ndarray, n_dets: int, null_logit: float = 0.0) -> np.ndarray:
    """Eq. 8 on sparse pairs: ``P(i, j) = exp(l_ij) / (exp(null) + sum_j' exp(l_ij'))`` per detection ``i``."""
    if len(logits) == 0:
        return np.zeros(0)
    if (len(set(det_rows.tolist())) if len(det_rows) <= 64 else np.count_nonzero(np.bincount(det_rows))) == len(det_rows):
        # every detection has one pair (the usual case): the same values without the scatter / gather
        top1 = np.maximum(logits, float(null_logit))
        e = np.exp(logits - top1)
        return e / (np.exp(null_logit - top1) + e)
    top = np.full(n_dets, float(null_logit))
    np.maximum.at(top, det_rows, logits)
    e = np.exp(logits - top[det_rows])
    z = np.exp(null_logit - top) + np.bincount(det_rows, weights=e, minlength=n_dets)
    return e / z[det_rows]
