"""Shared piece of the ops' custom batching rules (``jax.custom_batching.custom_vmap``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["with_batch_axis"]


def with_batch_axis(axis_size: int, in_batched, args: tuple) -> tuple:
    """``args`` with every leaf that ``in_batched`` (the rule's flags, same structure) marks
    unbatched broadcast to a leading [axis_size] axis, so a rule can loop over one batch."""

    def lead(x, is_batched):
        return jnp.asarray(x) if is_batched else jnp.broadcast_to(x, (axis_size, *jnp.shape(x)))

    return jax.tree_util.tree_map(lead, tuple(args), tuple(in_batched))
