"""The render device of a worker from Ray's GPU ids and CUDA_VISIBLE_DEVICES (pure; no Ray)."""

import pytest

from objnav_jax_workers.placement import render_device


@pytest.mark.parametrize(
    "gpu_ids, visible, fallback, expected",
    [
        ([], None, 0, 0),  # no GPU reserved: sim.gpu_device_id as configured
        ([], "0,1", -1, -1),  # CPU fallback kept
        ([3], "3", 0, 0),  # Ray's usual case: only the assigned GPU is visible, as device 0
        (["3"], "3", 0, 0),
        ([5, 6], "5,6", 0, 0),  # two GPUs reserved: render on the first
        ([6], "2,4,6", 0, 2),  # a node whose raylet saw only 2,4,6: node GPU 6 is ordinal 2
        ([2], None, 0, 2),  # nothing hides devices: the ordinal is the id
        (["GPU-ab12"], "GPU-ff00, GPU-ab12", 0, 1),  # UUIDs
    ],
)
def test_render_device_maps_the_assigned_id_through_cuda_visible_devices(gpu_ids, visible, fallback, expected):
    assert render_device(gpu_ids, visible, fallback) == expected


@pytest.mark.parametrize("gpu_ids, visible", [([3], "0,1"), ([3], ""), (["GPU-ab12"], None)])
def test_an_assigned_gpu_that_is_not_visible_is_an_error(gpu_ids, visible):
    with pytest.raises(ValueError, match="GPU"):
        render_device(gpu_ids, visible, 0)
