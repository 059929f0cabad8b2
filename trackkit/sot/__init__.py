"""trackkit.sot: MATNet-style 3D single-object tracking (seed ``001_f8dfbac51ce42990.txt`` §III-C/D, §IV).

:class:`SingleObjectTracker3D` re-finds one target among candidate 3D boxes per frame, with human
size priors (:mod:`.priors`), the five-step anti-shake refinement (:mod:`.refine`) and the step-5
MLP proposal selector (:mod:`.selector`); :mod:`.run` runs KITTI tracklets one-pass.
"""
from .priors import HUMAN_PRIORS, SizePrior, prior_mask, size_prior
from .refine import (
                     box_centres,
                     choose_proposal,
                     fill_in,
                     motion_trend,
                     refinement_outcome,
                     refinement_triggered,
                     region_mask,
                     rescore,
                     search_region,
)
from .run import SOTRun, evaluate_runs, fit_selector, iter_kitti_tracklets, run_kitti_sot, track_tracklet
from .selector import FEATURE_NAMES, ProposalSelector, label_proposals, selector_training_data
from .tracker import KITTI_CONSTANTS, SingleObjectTracker3D, SOTConfig, SOTResult, SOTState, responses

__all__ = ["FEATURE_NAMES", "HUMAN_PRIORS", "KITTI_CONSTANTS", "ProposalSelector", "SOTConfig", "SOTResult",
           "SOTRun", "SOTState", "SingleObjectTracker3D", "SizePrior", "box_centres", "choose_proposal",
           "evaluate_runs", "fill_in", "fit_selector", "iter_kitti_tracklets", "label_proposals", "motion_trend",
           "prior_mask", "refinement_outcome", "refinement_triggered", "region_mask", "rescore", "responses",
           "run_kitti_sot", "search_region", "selector_training_data", "size_prior", "track_tracklet"]
