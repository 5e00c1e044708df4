"""The AVX2 cap (kpwork.isa): which CPUs it acts on, that each library honours it, and what
the machine string then says."""

import json
import os
import subprocess
import sys

import pytest

from kpwork import isa

AVX512 = {"fpu", "sse4_2", "avx", "avx2", "fma", "avx512f", "avx512_vnni"}
AVX2 = {"fpu", "sse4_2", "avx", "avx2", "fma"}


def test_the_pin_acts_only_on_a_cpu_with_more_than_avx2():
    env = {}
    assert isa.pin(env, AVX512) == isa.pin_values(AVX512) and env == isa.pin_values(AVX512)
    assert set(env) == set(isa.PIN_ENV) and env["OPENCV_CPU_DISABLE"] == "AVX512F"
    env = {}
    assert isa.pin(env, AVX2) == {} and env == {}
    assert isa.pin({}, {"asimd", "sve"}) == {}  # an ARM CPU: nothing to cap


def test_the_pin_keeps_what_the_user_set_and_can_be_switched_off():
    env = {"ATEN_CPU_CAPABILITY": "default"}
    set_now = isa.pin(env, AVX512)
    assert env["ATEN_CPU_CAPABILITY"] == "default" and "ATEN_CPU_CAPABILITY" not in set_now
    assert isa.pin({isa.NATIVE_VAR: "1"}, AVX512) == {}


def test_a_pinned_avx512_cpu_runs_avx2_kernels_and_says_it_is_capped():
    pinned = isa.pin_values(AVX512)
    assert isa.capped(pinned, AVX512) and not isa.capped({}, AVX512)
    assert not isa.capped(isa.pin_values(AVX2), AVX2)  # an AVX2 CPU has nothing to cap
    # named as itself plus the cap: verify compares it with an AVX2 CPU as another machine
    words = isa.machine(pinned, AVX512).split()
    assert "avx512f" in words and words[-1] == isa.CAPPED
    assert isa.CAPPED not in isa.machine({}, AVX512) and isa.CAPPED not in isa.machine({}, AVX2)
    # one variable changed by the user: that library runs natively, so the string says so
    assert not isa.capped({**pinned, "ATEN_CPU_CAPABILITY": "avx512"}, AVX512)
    assert not isa.capped({**pinned, isa.NATIVE_VAR: "1"}, AVX512)


_PROBE = """
import json, os, sys
{first}
import cv2, numpy, torch
from kpwork import isa
torch.ones(8) + 1  # torch picks its kernels on the first op
native = isa._loaded_natively(os.environ, isa.cpu_flags())
print(json.dumps({{"native": native, "machine": isa.machine(),
                  "torch": torch.backends.cpu.get_cpu_capability(),
                  "numpy_v4": bool(numpy._core._multiarray_umath.__cpu_features__.get("X86_V4")),
                  "cv2_avx512": bool(cv2.checkHardwareSupport(isa.CV_CPU_AVX_512F))}}))
"""


def _probe(first: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in isa.PIN_ENV}
    out = subprocess.run(
        [sys.executable, "-c", _PROBE.format(first=first)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return {**json.loads(out.stdout.splitlines()[-1]), "stderr": out.stderr}


@pytest.mark.skipif(not isa.wants_pin(isa.cpu_flags()), reason="this CPU has nothing above AVX2")
def test_every_library_runs_avx2_kernels_when_kpwork_is_imported_first():
    got = _probe("import kpwork")
    # each library's own report, not the module's reading of the environment
    assert got["torch"] == "AVX2" and not got["numpy_v4"] and not got["cv2_avx512"]
    assert got["native"] == [] and got["machine"].split()[-1] == isa.CAPPED
    assert "OPENCV:" not in got["stderr"]  # no warning about a group this CPU lacks


@pytest.mark.skipif(not isa.wants_pin(isa.cpu_flags()), reason="this CPU has nothing above AVX2")
def test_numpy_loaded_before_kpwork_runs_natively_and_the_machine_string_says_so():
    got = _probe("import numpy")
    assert got["numpy_v4"] and "numpy" in got["native"]
    assert isa.CAPPED not in got["machine"].split()


def test_this_test_process_is_pinned_where_the_cpu_asks_for_it():
    # conftest imports kpwork before numpy and torch
    flags = isa.cpu_flags()
    assert not isa.wants_pin(flags) or isa._loaded_natively(os.environ, flags) == []


def test_opencv_is_asked_to_disable_only_the_groups_the_cpu_has():
    skx = AVX2 | {"avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"}
    assert isa.pin_values(skx)["OPENCV_CPU_DISABLE"] == "AVX512F,AVX512-COMMON,AVX512-SKX"
    clx = skx | {"avx512_vnni"}
    assert isa.pin_values(clx)["OPENCV_CPU_DISABLE"].endswith("AVX512-SKX,AVX512-CLX")


def test_main_runs_a_command_with_the_cap_in_its_environment():
    # make lab's way in: the command (JupyterLab there) and its kernels inherit the cap
    env = {k: v for k, v in os.environ.items() if k not in isa.PIN_ENV}
    child = "import os; print(os.environ.get('ATEN_CPU_CAPABILITY'))"
    out = subprocess.run(
        [sys.executable, "-c", "import sys, kpwork.isa as i; i.main(sys.argv[1:])"]
        + [sys.executable, "-c", child],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    want = "avx2" if isa.wants_pin(isa.cpu_flags()) else "None"
    assert out.stdout.split()[-1] == want
