"""Tracker fusion (Breuers et al., seed ``003_dfee718529244d9b.txt``): bounding-box context features,
the per-tracker FP-SVM, and Union / Intersection / SVM-Union combination of several trackers' outputs.

Works on any trackers' results (tables with ``frames``, ``ids``, ``boxes`` xyxy, e.g.
:class:`trackkit.io.mot.MotTable`)::

    from trackkit.fusion import FPConfig, FPModel, combine, context_features, train_fp_classifier
    from trackkit.fusion.labels import label_mot

    X = context_features(res.frames, res.boxes, det.frames, det.boxes)   # seed §3 features
    model = train_fp_classifier(X, label_mot(gt, res), FPConfig())        # per tracker
    model.save("sort.npz")                                                # pickle-free .npz
    keep = [FPModel.load(m).keep(context_features(r.frames, r.boxes, det.frames, det.boxes))
            for m, r in zip(["sort.npz", "lmot.npz"], [res_sort, res_lmot])]
    fused = combine([res_sort, res_lmot], "svm-union", keep=keep)         # Algorithm 1
"""
from .classifier import (
                         FPConfig,
                         FPModel,
                         leave_one_sequence_out,
                         loso_cross_validate,
                         make_pipeline,
                         train_fp_classifier,
)
from .combine import (
                         METHODS,
                         Fused,
                         ResultTable,
                         combine,
                         combine_stream,
                         group_frame,
                         intersection,
                         svm_union,
                         union,
)
from .features import FEATURE_NAMES, FeatureConfig, context_features

__all__ = [
                         "FEATURE_NAMES",
                         "METHODS",
                         "FPConfig",
                         "FPModel",
                         "FeatureConfig",
                         "Fused",
                         "ResultTable",
                         "combine",
                         "combine_stream",
                         "context_features",
                         "group_frame",
                         "intersection",
                         "leave_one_sequence_out",
                         "loso_cross_validate",
                         "make_pipeline",
                         "svm_union",
                         "train_fp_classifier",
                         "union",
]
