"""Which GPU this process renders on: the ids Ray assigned, as this process numbers them.

Ray gives an actor that reserved GPUs (``ray.gpus_per_worker``, ``vlm.num_gpus``) the node's ids
of those GPUs (``ray.get_gpu_ids()``, e.g. ``[3]``) and sets ``CUDA_VISIBLE_DEVICES`` of the
process to them (``"3"``). CUDA, and so JAX and habitat-sim (whose ``gpu_device_id`` is a CUDA
ordinal; Magnum picks the EGL device whose ``EGL_CUDA_DEVICE_NV`` is that ordinal), then number
the visible GPUs from 0 in that order: node GPU 3 is device 0 here. :func:`render_device` is
that mapping; it is pure (no Ray, no CUDA) so that it is tested anywhere.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["render_device"]


def render_device(gpu_ids: Sequence[int | str], cuda_visible_devices: str | None, fallback: int) -> int:
    """The CUDA ordinal in this process of the first GPU Ray assigned.

    Args:
      gpu_ids: ``ray.get_gpu_ids()`` (node ids, ints or strings such as ``"3"`` or a GPU UUID);
        empty when the process reserved no GPU.
      cuda_visible_devices: this process's ``CUDA_VISIBLE_DEVICES`` (None: unset, then every
        node GPU is visible and its ordinal is its id).
      fallback: the device to use with no GPU assigned (``sim.gpu_device_id``; habitat's CPU
        fallback to -1 on a machine without an NVIDIA GPU applies after this).
    Returns:
      ``fallback`` with no GPU assigned, else the position of ``gpu_ids[0]`` among the visible
      devices. Raises ValueError when the assigned GPU is not visible (a misconfigured node).
    """
    if not gpu_ids:
        return int(fallback)
    first = str(gpu_ids[0]).strip()
    if cuda_visible_devices is None:
        if not first.isdigit():
            raise ValueError(f"GPU {first!r} assigned but CUDA_VISIBLE_DEVICES is unset: its ordinal is unknown")
        return int(first)
    visible = [v.strip() for v in cuda_visible_devices.split(",") if v.strip()]
    if first not in visible:
        raise ValueError(f"GPU {first!r} assigned by Ray is not in CUDA_VISIBLE_DEVICES={cuda_visible_devices!r}")
    return visible.index(first)
