"""Inference copies of the nets: BatchNorm folded and traced, the same function at any input
shape, rebuilt when the weights change."""

import numpy as np
import pytest
import torch
from torch import nn

from kpwork import torchkit as knn
from kpwork.detector import CoarseNet, ContextNet, RefineNet
from kpwork.inpaint import InpaintNet, NetConfig


def _with_bn_stats(net: nn.Module, x: torch.Tensor) -> nn.Module:
    """Non-trivial running statistics and affine parameters in every BatchNorm."""
    torch.manual_seed(1)
    for m in net.modules():
        if isinstance(m, nn.BatchNorm2d):
            nn.init.uniform_(m.weight, 0.5, 1.5)
            nn.init.uniform_(m.bias, -0.2, 0.2)
    net.train()
    with torch.no_grad():
        for _ in range(3):
            net(x + torch.randn_like(x))
    return net.eval()


@pytest.mark.parametrize(
    "make, shape",
    [
        (lambda: CoarseNet(4, 8), (2, 3, 64, 80)),
        (lambda: RefineNet(4, 8, 4), (2, 4, 32, 32)),
        (lambda: ContextNet(4, 8, 64), (2, 4, 64, 64)),
        (lambda: InpaintNet(NetConfig(8, 2, 32, scale=1.0)), (2, 4, 32, 32)),
    ],
)
def test_fused_net_computes_the_same_function(make, shape):
    torch.manual_seed(0)
    net = make()
    for m in net.modules():  # regression heads start at zero: make the output depend on x
        if isinstance(m, nn.Linear):
            nn.init.normal_(m.weight, 0, 0.1)
    x = torch.randn(shape)
    net = _with_bn_stats(net, x)
    fused = knn.fuse_conv_bn(net)
    assert not any(isinstance(m, nn.BatchNorm2d) for m in fused.modules())  # all folded
    with torch.no_grad():
        a, b = net(x), fused(x)
    assert a.abs().max() > 1e-3
    torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-5)
    assert any(isinstance(m, nn.BatchNorm2d) for m in net.modules())  # original untouched
    traced = knn.compile_for_inference(net, x)
    assert isinstance(traced, torch.jit.ScriptModule)  # tracing worked: not the fallback
    others = [x, x[:1], torch.cat([x, x])]  # any batch size
    if not isinstance(net, ContextNet):  # fully convolutional: any image size too
        others.append(x[..., : shape[-2] // 2, :])
    for xx in others:
        with torch.no_grad():
            torch.testing.assert_close(traced(xx), net(xx), rtol=1e-4, atol=1e-5)


def test_inference_cache_follows_weight_updates():
    torch.manual_seed(0)
    x = torch.randn(2, 3, 64, 80)
    net = _with_bn_stats(CoarseNet(4, 8), x)
    cache = knn.InferenceCache()
    with torch.no_grad():
        torch.testing.assert_close(cache(net, x), net(x), rtol=1e-4, atol=1e-5)
    first = cache._nets[id(net)][1]
    cache(net, x)
    assert cache._nets[id(net)][1] is first  # unchanged weights: not rebuilt
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    net.train()
    net(x).square().mean().backward()
    opt.step()
    net.eval()
    with torch.no_grad():
        torch.testing.assert_close(cache(net, x), net(x), rtol=1e-4, atol=1e-5)
    assert cache._nets[id(net)][1] is not first


def test_one_cycle_follows_torch_one_cycle_lr_and_depends_on_steps_only():
    opt = torch.optim.SGD(nn.Linear(2, 1).parameters(), lr=1.0)
    ref_opt = torch.optim.SGD(nn.Linear(2, 1).parameters(), lr=1.0)
    ref = torch.optim.lr_scheduler.OneCycleLR(
        ref_opt, 0.1, total_steps=50, pct_start=0.1, cycle_momentum=False
    )
    s = knn.OneCycle(opt, 0.1, 50)
    for _ in range(49):  # torch's step-counted one-cycle curve
        assert opt.param_groups[0]["lr"] == pytest.approx(ref.get_last_lr()[0], rel=1e-6)
        ref_opt.step()
        ref.step()
        s.step()
    assert opt.param_groups[0]["lr"] == pytest.approx(0.1 / 25e4)
    # a few-step training (the smoke profile's) still warms up and anneals
    s = knn.OneCycle(opt, 0.1, 3)
    rates = [opt.param_groups[0]["lr"]]
    for _ in range(3):
        s.step()
        rates.append(opt.param_groups[0]["lr"])
    assert all(np.isfinite(rates)) and rates[-1] == pytest.approx(0.1 / 25e4)
    with pytest.raises(ValueError, match="steps"):
        knn.OneCycle(opt, 0.1, 0)
    assert knn.trained_schedule({}) == knn.SCHEDULE
    assert knn.trained_schedule({"lr_schedule": knn.SCHEDULE_BUDGET}) == knn.SCHEDULE_BUDGET


def test_the_time_limit_names_the_stage_the_steps_and_the_param():
    import time

    knn.check_time_limit("x", time.perf_counter(), 1e6, 1, 2, "time_limit_s")  # within
    with pytest.raises(knn.TrainingTimeLimit, match=r"inpainter.*3 of 10 steps.*time_limit_s"):
        knn.check_time_limit("inpainter", time.perf_counter() - 5, 1.0, 3, 10, "time_limit_s")


def test_reproducible_restores_threads_and_determinism():
    before = (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled())
    with knn.reproducible(3, 1):
        assert torch.get_num_threads() == 1 and torch.are_deterministic_algorithms_enabled()
        a = torch.rand(3)
    with knn.reproducible(3, 1):
        assert torch.equal(torch.rand(3), a)
    assert (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()) == before
    with pytest.raises(ValueError, match="n_threads"):
        with knn.reproducible(0, 0):
            pass


@pytest.mark.parametrize("kernel, shift", [(4, 0.0), (3, 0.5)])
def test_down_conv_and_bilinear_upsampling_keep_a_ramp_in_place_only_with_an_even_kernel(
    kernel, shift
):
    """A box-filtered stride-2 level upsampled by torch's bilinear (align_corners=False)
    returns a linear ramp where it was for kernel 4; kernel 3 moves it half a pixel
    towards +x and +y (the inpainter and the detector before 2026-12-17)."""
    conv = knn.down_conv(1, 1, kernel, bias=False).double()
    with torch.no_grad():
        conv.weight.fill_(1.0 / kernel**2)
    v, u = torch.meshgrid(torch.arange(32.0), torch.arange(32.0), indexing="ij")
    ramp = (u + 2 * v).double()[None, None]
    down = conv(ramp)
    assert down.shape[-2:] == (16, 16)
    up = nn.functional.interpolate(down, scale_factor=2, mode="bilinear")
    inner = (slice(None), slice(None), slice(4, -4), slice(4, -4))
    moved = ramp - shift * (1 + 2)  # ramp at (u - shift, v - shift)
    torch.testing.assert_close(up[inner], moved[inner], atol=1e-9, rtol=0)


def test_down_conv_rejects_a_kernel_below_two():
    with pytest.raises(ValueError, match="kernel"):
        knn.down_conv(1, 1, 1)
