"""kpwork: a workbook of reproducible experiments in vision-based robot keypoint research."""

__version__ = "0.1.0"
