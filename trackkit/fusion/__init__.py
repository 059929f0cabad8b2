"""Tracker fusion (Breuers et al., seed ``003_dfee718529244d9b.txt``): bounding-box context features,
the per-tracker FP-SVM, and Union / Intersection / SVM-Union combination of several trackers' outputs.
"""
from .classifier import (FPConfig, FPModel, leave_one_sequence_out, loso_cross_validate, make_pipeline,
                         train_fp_classifier)
from .combine import METHODS, Fused, ResultTable, combine, group_frame, intersection, svm_union, union
from .features import FEATURE_NAMES, FeatureConfig, context_features

__all__ = ["FEATURE_NAMES", "FeatureConfig", "context_features", "FPConfig", "FPModel", "make_pipeline",
           "train_fp_classifier", "leave_one_sequence_out", "loso_cross_validate", "METHODS", "Fused",
           "ResultTable", "combine", "group_frame", "union", "intersection", "svm_union"]
