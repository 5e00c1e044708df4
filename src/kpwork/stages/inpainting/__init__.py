"""Notebook 03 (inpainting): its setup from params, the training patches of a paired dataset,
the training, inpainted datasets, scores, figures and metrics.

An inpainted dataset mirrors its source: ``<out>/<split>/images/000000.png`` (the marker image
with the markers inpainted away), the source's ``labels/`` and ``coco.json`` copied, and a
``manifest.json`` naming the source, the method, the model's checksum and every file's
checksum. It is written to a hidden partial folder and renamed when complete.

A package split along its sections to keep each file under 600 lines: :mod:`.fills` and
:mod:`.sections`, and :mod:`.fair` (the fair ``learned`` inpainter's training data)."""

from .fair import (  # noqa: F401
    fair_training_data,
    placed_examples,
    placement_study,
    placer,
    real_mask_shapes,
    unpaired_split,
    validation_scores,
)
from .fills import (  # noqa: F401
    LABELS,
    NET_METHODS,
    _file_sha,
    _Job,
    _run_item,
    comparison_crops,
    exemplar_bank,
    fill_offsets,
    fill_splits,
    inpaint_dataset,
    label,
    mask_scale,
    record_exemplar_map,
    record_map,
    record_marker_map,
    record_markers,
    score_split,
    speed,
    summarize,
    training_patches,
)
from .sections import (  # noqa: F401
    TrainingData,
    comparison_panels,
    inpaint_all,
    mask_examples,
    model_paths,
    net_config,
    offsets_table,
    patch_size,
    stage_metrics,
    train_config,
    train_or_reuse,
    training_data,
    training_figure,
)
