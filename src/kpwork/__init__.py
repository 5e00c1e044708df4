"""kpwork: a workbook of reproducible experiments in vision-based robot keypoint research."""

import os

# OpenMP threads that spin while they wait make torch 20x slower as soon as another process
# wants a core (measured on this 2-core machine: 6.4 s against 0.45 s per inpainter step with
# PASSIVE, 2 threads each time). Set before torch loads its OpenMP runtime: kpwork.run sets it
# for every notebook kernel, and importing kpwork first sets it for a session.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# every float kernel at AVX2 on an AVX-512 CPU, so that the figures are an AVX2 CPU's to the
# last bit (kpwork.isa); for the libraries loaded after this and every child process
from . import isa as _isa  # noqa: E402

_isa.pin()

__version__ = "0.1.0"
