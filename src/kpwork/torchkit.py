"""Torch plumbing shared by the trained models (inpainter, detector): device choice, the
optimiser and its schedule, checkpoints written atomically, and BatchNorm folded into the
convolutions for inference."""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import threading
import time
import warnings
from pathlib import Path

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from .fileio import atomic_write_bytes, atomic_write_text, remake_hint


def device(name: str = "auto") -> torch.device:
    """``"auto"``: CUDA when present, else the CPU; otherwise the named device."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


SCHEDULE = "one-cycle over steps only"  # recorded in checkpoints trained with it
SCHEDULE_BUDGET = "one-cycle over steps or budget"  # checkpoints whose anneal followed a clock


def trained_schedule(meta: dict) -> str:
    """The rate schedule a checkpoint's ``meta`` says trained it (older ones have no record)."""
    return meta.get("lr_schedule", SCHEDULE)


class OneCycle:
    """A one-cycle learning rate over a training's steps: cosine up from ``lr / 25`` to ``lr``
    over the first ``pct_start`` of the steps, cosine down to ``lr / 25e4`` after
    (OneCycleLR's curve and defaults, without its momentum cycling). Hand-written because
    torch's ``OneCycleLR`` divides by zero-length phases for the few-step trainings of the
    smoke profile; the curve is the same (a test compares them).

    The rate depends on the step count alone, never on the clock: the same params give the
    same training on any machine, however fast.
    """

    def __init__(
        self, opt: torch.optim.Optimizer, lr: float, steps: int, pct_start: float | None = None
    ) -> None:
        if steps < 1:
            raise ValueError(f"a schedule needs steps >= 1, got {steps}")
        self.opt, self.lr, self.steps = opt, float(lr), int(steps)
        self.pct_start = min(0.3, max(0.1, 3 / steps)) if pct_start is None else pct_start
        self.done = 0
        self._set(self.lr_at(0))

    def lr_at(self, step: int) -> float:
        """The rate at optimiser step ``step`` (0-based): OneCycleLR's cosine phases, warm-up to
        step ``pct_start * steps - 1``, anneal to step ``steps - 1``."""

        def cos(a: float, b: float, t: float) -> float:
            return b + (a - b) * 0.5 * (1 + math.cos(math.pi * min(max(t, 0.0), 1.0)))

        lo, hi, end = self.lr / 25, self.lr, self.lr / 25e4
        x = min(max(step, 0), self.steps)
        e1, e2 = self.pct_start * self.steps - 1, self.steps - 1
        if x <= e1:
            return cos(lo, hi, x / e1)
        return cos(hi, end, (x - e1) / max(e2 - e1, 1e-9))

    def _set(self, lr: float) -> None:
        for g in self.opt.param_groups:
            g["lr"] = lr

    def step(self) -> None:
        """After each optimiser step: the rate for the next one."""
        self.done += 1
        self._set(self.lr_at(self.done))


def optimiser(params, lr: float, steps: int):
    """AdamW (weight decay 1e-4) with a :class:`OneCycle` schedule over ``steps``; the warm-up
    is 10 % of the steps but at least 3 and at most 30 %."""
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    return opt, OneCycle(opt, lr, steps)


class TrainingTimeLimit(RuntimeError):
    """A training ran past its wall-clock limit: the stage stops and saves nothing."""


def check_time_limit(
    what: str, t0: float, limit_s: float, done: int, planned: int, param: str
) -> None:
    """Raise :class:`TrainingTimeLimit` when more than ``limit_s`` seconds passed since ``t0``.

    The limit is a guard against a run that would take far longer than expected (a slow or
    busy machine, a params typo); it never shortens a training into different figures.
    """
    elapsed = time.perf_counter() - t0
    if elapsed > limit_s:
        raise TrainingTimeLimit(
            f"{what}: {elapsed:.0f} s after {done} of {planned} steps passed the wall-clock "
            f"limit {param} = {limit_s:g} s; nothing was saved. Raise {param} (a slower "
            f"machine) or lower the step counts (other figures)"
        )


@contextlib.contextmanager
def reproducible(seed: int, n_threads: int):
    """A training block whose result depends only on its inputs: torch's generator seeded,
    ``n_threads`` intra-op threads (the thread count changes float sums' order, so it is a
    training parameter, not the machine's core count) and torch's deterministic algorithms;
    the previous settings are restored after."""
    if n_threads < 1:
        raise ValueError(f"n_threads must be >= 1, got {n_threads}")
    was_det = torch.are_deterministic_algorithms_enabled()
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    try:
        with threads(n_threads):
            yield
    finally:
        torch.use_deterministic_algorithms(was_det)


def timing_path(path: str | Path) -> Path:
    """The JSON beside a checkpoint that holds how long its training took (kept out of the
    checkpoint so that its bytes depend on the training's inputs alone)."""
    path = Path(path)
    return path.with_name(path.name + ".timing.json")


def load_timing(path: str | Path) -> dict:
    """The timing written beside the checkpoint at ``path``; {} when there is none."""
    try:
        return json.loads(timing_path(path).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def save_checkpoint(path: str | Path, obj: dict, timing: dict | None = None) -> None:
    """``torch.save`` of ``obj`` to ``path``, written atomically; ``timing`` (seconds, not
    part of what the training computed) goes to :func:`timing_path` first, so a checkpoint
    never stands beside another training's timing."""
    if timing is not None:
        atomic_write_text(timing_path(path), json.dumps(timing, indent=1))
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(Path(path), buf.getvalue())


# What each kind of checkpoint holds at its top level: how a loader tells a detector from an
# inpainter (neither writes its kind, so that checkpoints keep the bytes they had).
CHECKPOINT_KEYS = {
    "detector": ("config", "coarse", "refine"),
    "inpainter": ("config", "state_dict"),
}
CHECKPOINT_MAKERS = {"detector": "04_train_keypoints", "inpainter": "03_inpainting"}


def checkpoint_kind(ck) -> str | None:
    """``"detector"`` or ``"inpainter"`` for a loaded kpwork checkpoint, else None."""
    if not isinstance(ck, dict):
        return None
    for kind, keys in CHECKPOINT_KEYS.items():
        if all(k in ck for k in keys):
            return kind
    return None


def load_checkpoint(
    path: str | Path, missing: type[Exception], what: str, kind: str | None = None
) -> dict:
    """The dict saved by :func:`save_checkpoint`, on the CPU.

    Raises ``missing`` naming ``path`` when the file does not exist, cannot be read by torch
    (empty, truncated, not a checkpoint) or, with ``kind`` (``"detector"``, ``"inpainter"``),
    holds another kind of checkpoint; the message says which stage remakes it.
    """
    path = Path(path)
    hint = f"; {remake_hint(CHECKPOINT_MAKERS[kind])} makes it" if kind in CHECKPOINT_MAKERS else ""
    if not path.exists():
        raise missing(f"no {what} at {path}{hint}")
    try:
        # weights_only=False: configs hold numpy scalars, which the safe unpickler refuses
        ck = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - torch and pickle raise many types; all mean "unreadable"
        size = path.stat().st_size
        raise missing(
            f"cannot read {what} {path} ({size} bytes: empty, truncated or not a "
            f"torch checkpoint): {type(e).__name__}: {e}{hint}"
        ) from e
    found = checkpoint_kind(ck)
    if kind is not None and found != kind:

        def a(k: str) -> str:
            return ("an " if k[0] in "aeiou" else "a ") + k

        got = f"{a(found)} checkpoint" if found else "not a kpwork checkpoint"
        raise missing(f"{path} is {got}, not {a(kind)} checkpoint (a {what} was asked for){hint}")
    return ck


def check_robot(path: str | Path, meta: dict, robot: str | None, error: type[Exception]) -> None:
    """``error`` naming ``path`` when the checkpoint's ``meta`` records another robot than
    ``robot``. A checkpoint trained before robots were recorded passes (nothing to compare)."""
    have = (meta or {}).get("robot")
    if robot is not None and have is not None and have != robot:
        raise error(f"{path} is a detector of the {have!r} robot, asked for one of {robot!r}")


def down_conv(i: int, o: int, kernel: int = 4, bias: bool = True) -> nn.Conv2d:
    """Stride-2 convolution halving H and W (even sizes), output cell c centred at input
    pixel 2c + 0.5 for an even ``kernel`` (2c for an odd one).

    torch's bilinear upsampling by 2 (``align_corners=False``) puts input cell c at output
    pixel 2c + 0.5, so only the even kernel returns an encoder's features to where they were
    computed; the odd one displaces them by half an output pixel per level, towards +x and +y.
    """
    if kernel < 2:
        raise ValueError(f"stride-2 kernel must be >= 2, got {kernel}")
    return nn.Conv2d(i, o, kernel, 2, (kernel - 1) // 2, bias=bias)


def fuse_conv_bn(net: nn.Module) -> nn.Module:
    """An eval-mode copy of ``net`` in which every ``Conv2d`` followed directly by a
    ``BatchNorm2d`` inside an ``nn.Sequential`` is one convolution (torch's
    ``fuse_conv_bn_eval``), the BatchNorm replaced by ``Identity``. The same function up to
    float rounding, without the separate memory pass per normalisation; ``net`` is untouched.
    """
    net = copy.deepcopy(net).eval()
    for m in net.modules():
        if hasattr(m, "fold_bn"):  # a module whose BatchNorms follow sums of convolutions
            m.fold_bn()
        if not isinstance(m, nn.Sequential):
            continue
        names = list(m._modules)
        for a, b in zip(names, names[1:], strict=False):
            conv, bn = m._modules[a], m._modules[b]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                m._modules[a] = fuse_conv_bn_eval(conv, bn)
                m._modules[b] = nn.Identity()
    return net


def scale_conv(conv: nn.Conv2d, bn: nn.BatchNorm2d, with_shift: bool) -> nn.Conv2d:
    """``conv`` times ``bn``'s per-channel scale (eval mode), plus its shift when
    ``with_shift``: for ``bn(a(x) + b(y))``, fold ``bn`` into ``a`` with the shift and into
    ``b`` without it."""
    if with_shift:
        return fuse_conv_bn_eval(conv, bn)
    out = copy.deepcopy(conv)
    s = bn.weight / torch.sqrt(bn.running_var + bn.eps)
    out.weight = nn.Parameter(conv.weight * s.reshape(-1, 1, 1, 1), requires_grad=False)
    if conv.bias is not None:
        out.bias = nn.Parameter(conv.bias * s, requires_grad=False)
    return out


def compile_for_inference(net: nn.Module, example: torch.Tensor) -> nn.Module:
    """:func:`fuse_conv_bn` of ``net``, then traced, frozen and optimised for inference by
    TorchScript (which fuses each convolution with its activation through oneDNN: half the
    time of the eager net on this CPU). The traced graph takes any batch and image size the
    net does. TorchScript is deprecated in favour of ``torch.compile``, whose compile time
    (tens of seconds per net and input shape) a notebook training five detectors cannot pay;
    where tracing fails, the folded eager net is returned."""
    fused = fuse_conv_bn(net)
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the deprecation notices of torch.jit
            traced = torch.jit.freeze(torch.jit.trace(fused, example))
            return torch.jit.optimize_for_inference(traced)
    except Exception:  # noqa: BLE001 - any tracing failure leaves the eager path, same result
        return fused


@contextlib.contextmanager
def threads(n: int):
    """torch's intra-op thread count set to ``n`` inside the block, restored after."""
    old = torch.get_num_threads()
    if n != old:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if n != old:
            torch.set_num_threads(old)


class InferenceCache:
    """Runs a net's inference copy (:func:`compile_for_inference`), rebuilt only when the
    net's parameters or buffers changed since (an optimiser step, a BatchNorm update in
    train mode or ``load_state_dict`` bumps their version counters), so that validation
    during training and inference after it both run the current weights.

    Inputs of at most ``single_thread_numel`` elements run on one thread. kpwork sets
    ``OMP_WAIT_POLICY=PASSIVE`` (see ``kpwork/__init__``): waiting OpenMP threads sleep, so
    each small convolution pays a wake-up. On this 2-core CPU the batch-1 detector took
    56 ms on two threads and 30 ms on one (26 ms on two spinning threads, which took 500 ms
    as soon as a second process ran)."""

    def __init__(self, single_thread_numel: int = 1 << 20) -> None:
        self._nets: dict[int, tuple[tuple, nn.Module]] = {}
        self._lock = threading.Lock()
        self.single_thread_numel = single_thread_numel

    @torch.no_grad()
    def __call__(self, net: nn.Module, x: torch.Tensor) -> torch.Tensor:
        key = tuple(t._version for t in net.state_dict(keep_vars=True).values())
        with self._lock:  # callers on several threads (the inpainter's windows) build once
            hit = self._nets.get(id(net))
            if hit is None or hit[0] != key:
                hit = self._nets[id(net)] = (key, compile_for_inference(net, x))
        small = x.numel() <= self.single_thread_numel and x.device.type == "cpu"
        with threads(1 if small else torch.get_num_threads()):
            return hit[1](x)


def trained_otherwise(asked: dict, checkpoint: dict) -> dict:
    """{key: (checkpoint's value, asked value)} for every key of ``asked`` whose value the
    checkpoint's record differs in (tuples and lists compare alike: checkpoints store
    either): what a "reuse the trained model" option must refuse and name."""

    def listed(v):
        return list(v) if isinstance(v, tuple) else v

    return {
        k: (checkpoint.get(k), v)
        for k, v in asked.items()
        if listed(checkpoint.get(k)) != listed(v)
    }


def settings_otherwise(model, net_cfg, train_cfg, data: dict) -> dict:
    """:func:`trained_otherwise` of a loaded model (its ``cfg`` dataclass and the ``train``
    settings and ``data`` keys of its ``meta``) against the asked net and training configs
    and the asked values of the ``data`` keys (the training set's identity): the one check
    behind every ``load_trained``."""
    from dataclasses import asdict

    asked = {"net." + k: v for k, v in asdict(net_cfg).items()}
    asked.update({"train." + k: v for k, v in asdict(train_cfg).items()})
    asked.update(data)
    have = {"net." + k: v for k, v in asdict(model.cfg).items()}
    have.update({"train." + k: v for k, v in model.meta.get("train", {}).items()})
    have.update({k: model.meta.get(k) for k in data})
    return trained_otherwise(asked, have)
