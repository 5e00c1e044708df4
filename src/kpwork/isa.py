"""One instruction set for every float kernel, so that figures reproduce across x86 CPUs.

numpy, OpenBLAS, OpenCV, torch (ATen, oneDNN, MKL) each pick their kernels at run time from
the vector instructions the CPU has. An AVX-512 CPU and an AVX2 CPU then sum in other orders
and round differently, and a training run ends elsewhere: the smoke detectors of notebook 04,
08 and 09 moved by up to 100 % between the two (docs/findings/reproducibility.md). Each
library has an environment variable that caps its dispatch; on a CPU with AVX-512,
:func:`pin` caps all of them at AVX2, which every x86 CPU this workbook targets has. The
smoke figures of every notebook are then an AVX2 CPU's to the last bit (measured against the
references made on an AVX2 CPU); the default profile's longer trainings not all
(:func:`machine`).

The variables are read when each library loads (numpy, OpenBLAS, OpenCV) or first runs a
kernel (torch, oneDNN), so :func:`pin` acts for libraries loaded after it and for every child
process: ``import kpwork`` calls it, ``kpwork.run`` starts notebook kernels with it in their
environment, ``make lab`` starts JupyterLab through :func:`main`. A session that
loaded numpy before kpwork runs numpy natively, and :func:`machine` then reads as uncapped.

``KPWORK_NATIVE_ISA=1`` switches the pin off (the fastest kernels, figures of this CPU only).
Written here because no library offers one switch for all of them; stdlib only, so that it can
run before numpy loads.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

# each library's own variable and the value that caps it at AVX2 (names from each project's
# documentation: numpy's "runtime dispatch" page, OpenBLAS's README, OpenCV's
# cv::checkHardwareSupport, ATen's cpu/Utils, oneDNN's "CPU dispatcher control", MKL's
# "Instruction Set Specific Dispatching")
PIN_ENV = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",
    "OPENCV_CPU_DISABLE": "",  # the AVX-512 groups this CPU has: _opencv_groups
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
}
# the vector instruction sets that decide which float kernels the libraries run, in the order
# kpwork.verify.machine writes them; those above AVX2 are the ones the pin turns off
ISA_FLAGS = (
    "avx512f",
    "avx512_bf16",
    "avx512_vnni",
    "amx_tile",
    "avx2",
    "fma",
    "avx",
    "sse4_2",
    "asimd",
    "sve",
)
_ABOVE_AVX2 = {"avx512f", "avx512_bf16", "avx512_vnni", "amx_tile"}
NATIVE_VAR = "KPWORK_NATIVE_ISA"
# the machine string's last word on a CPU whose libraries are capped at AVX2
CAPPED = "capped-at-avx2"
# OpenCV's AVX-512 dispatch groups and the /proc/cpuinfo flags each needs (core/src/system.cpp);
# OpenCV prints a warning to stderr for a group the CPU lacks, so only those it has are named
_SKX = {"avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"}
_OPENCV_GROUPS = (
    ("AVX512F", {"avx512f"}),
    ("AVX512-COMMON", {"avx512f", "avx512cd"}),
    ("AVX512-SKX", _SKX),
    ("AVX512-CNL", _SKX | {"avx512ifma", "avx512vbmi"}),
    ("AVX512-CLX", _SKX | {"avx512_vnni"}),
)
# OpenCV's cv::CPU_AVX_512F (core/cvdef.h); the Python module does not export the constant
CV_CPU_AVX_512F = 13


def cpu_flags(cpuinfo: str | None = None) -> set[str]:
    """The CPU's feature flags from ``/proc/cpuinfo`` (empty where there is none)."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return set()
    flags: set[str] = set()
    for line in cpuinfo.splitlines():
        key, _, val = line.partition(":")
        if key.strip() in ("flags", "Features"):
            flags |= set(val.split())
    return flags


def _opencv_groups(flags: set[str]) -> str:
    return ",".join(name for name, need in _OPENCV_GROUPS if need <= flags)


def pin_values(flags: set[str]) -> dict[str, str]:
    """The variables and values that cap every library at AVX2 on a CPU with these flags."""
    return {**PIN_ENV, "OPENCV_CPU_DISABLE": _opencv_groups(flags)}


def wants_pin(flags: set[str]) -> bool:
    """Whether a CPU with these flags runs other kernels than an AVX2 one: it has AVX2 and
    something above it."""
    return "avx2" in flags and bool(flags & _ABOVE_AVX2)


def pin(environ=None, flags: set[str] | None = None) -> dict[str, str]:
    """Cap every library's dispatch at AVX2 in ``environ`` (``os.environ``) where the CPU has
    more, unless ``KPWORK_NATIVE_ISA=1``; a variable the user set stays as it is. Returns the
    variables it set."""
    env = os.environ if environ is None else environ
    flags = cpu_flags() if flags is None else flags
    if env.get(NATIVE_VAR, "") == "1" or not wants_pin(flags):
        return {}
    set_now = {}
    for k, v in pin_values(flags).items():
        if k not in env:
            env[k] = v
            set_now[k] = v
    return set_now


def _loaded_natively(environ, flags: set[str]) -> list[str]:
    """The libraries of this process that run kernels above AVX2 although the pin is set:
    those loaded before it (or whose variable the user set to something else)."""
    native = []
    np_core = sys.modules.get("numpy._core._multiarray_umath")
    if np_core is not None and getattr(np_core, "__cpu_features__", {}).get("X86_V4"):
        native.append("numpy")
    cv2 = sys.modules.get("cv2")
    if cv2 is not None and hasattr(cv2, "checkHardwareSupport"):
        if cv2.checkHardwareSupport(CV_CPU_AVX_512F):
            native.append("opencv")
    torch = sys.modules.get("torch")
    if torch is not None:
        try:
            cap = torch.backends.cpu.get_cpu_capability()
        except AttributeError:
            cap = ""
        if cap.upper().startswith("AVX512"):
            native.append("torch")
    if any(environ.get(k) != v for k, v in pin_values(flags).items()):
        native.append("environment")
    return native


def capped(environ=None, flags: set[str] | None = None) -> bool:
    """Whether this process's libraries run AVX2 kernels on a CPU that has more: the pin is
    set and every library loaded so far took it."""
    env = os.environ if environ is None else environ
    flags = cpu_flags() if flags is None else flags
    return wants_pin(flags) and env.get(NATIVE_VAR, "") != "1" and not _loaded_natively(env, flags)


def machine(environ=None, flags: set[str] | None = None) -> str:
    """``"x86_64 avx2 fma avx sse4_2"``: the architecture and the CPU's :data:`ISA_FLAGS`,
    then :data:`CAPPED` where :func:`capped` (``platform.processor()`` where there is no
    ``/proc/cpuinfo``).

    A capped CPU is named as itself, not as an AVX2 one: the same kernels need not mean the
    same figures, since a library may choose by more than the instruction set (oneDNN
    blocks by cache size, for one). Measured (docs/findings/reproducibility.md): the smoke
    figures of a capped AVX-512 CPU equal an AVX2 CPU's bit for bit, notebook 03's default
    trained fills differ (mask PSNR by up to 6e-4 relative); so ``kpwork.verify`` compares
    the two at the cross-machine tolerances."""
    arch = platform.machine() or "unknown"
    flags = cpu_flags() if flags is None else flags
    if not flags:
        return f"{arch} {platform.processor()}".strip()
    have = [f for f in ISA_FLAGS if f in flags]
    return " ".join([arch, *have, *([CAPPED] if capped(environ, flags) else [])])


def main(argv: list[str] | None = None) -> None:
    """Run ``argv`` (a command) with the pin in its environment; ``make lab`` calls it as
    ``python -c 'import sys, kpwork.isa as i; i.main(sys.argv[1:])' jupyter lab`` (``-m``
    would import the module twice). Without a command, print the machine string and the
    variables."""
    argv = sys.argv[1:] if argv is None else argv
    pin()
    if not argv:
        print(machine())
        for k in PIN_ENV:
            if k in os.environ:
                print(f"{k}={os.environ[k]}")
        return
    os.execvp(argv[0], argv)
