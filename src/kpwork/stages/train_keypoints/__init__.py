"""Notebook 04 (keypoint training): its setup from params, the trainings of every condition
and seed, the evaluation against exact truth on the markerless test splits, the pass
ablation, figures, tables and metrics.

The detector is :mod:`kpwork.detector`, the trainings run as jobs of
:mod:`kpwork.keypoint_train`, the keypoint sets of each condition come from
:mod:`kpwork.datasets` (``load_labelled``, ``load_truth``) and the scores from
:mod:`kpwork.metrics`. A package split along its sections to keep each file under 600 lines:
:mod:`.trainings` (conditions, seeds, jobs, the check that the headline conditions trained
alike), :mod:`.evaluation` (scores, tables, panels, the pass ablation) and :mod:`.summary`
(seeds as mean and spread, the headline table, metrics)."""

from .evaluation import (  # noqa: F401
    ABLATION_COLUMNS,
    TABLE_COLUMNS,
    _halving,
    best_condition,
    draw_predictions,
    eval_panels,
    evaluate,
    evaluate_all,
    failure_panels,
    infer_ms,
    keypoint_tables,
    loss_figure,
    own_vs_clean_error,
    pass_ablation,
    pass_schedules,
    passes_study,
    steps_table,
    track_figure,
    training_gaps,
    trajectory,
)
from .summary import (  # noqa: F401
    SPLIT_SUFFIX,
    _suffix,
    headline_sentences,
    headline_table,
    seed_summary,
    spread_verdict,
    stage_metrics,
)
from .trainings import (  # noqa: F401
    ORACLE,
    UPPER_BOUND,
    available,
    check_alike,
    checkpoint_path,
    coarse_only_config,
    condition_label,
    condition_train_config,
    conditions,
    eval_splits,
    fairness_table,
    first_seed,
    headline,
    jobs,
    learned_protocol,
    n_seeds,
    net_kwargs,
    refine_robots,
    train_all,
    train_config,
)
