"""The agent state of one environment slot: a pytree of device arrays.

The agent holds one of these per slot and runs its map ops as a loop of single-slot jitted
calls with the state donated (updated in place); see :mod:`objnav_jax.agent.loop` for why a
loop and not ``vmap`` (measured). The host keeps only counters and model bookkeeping.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from objnav_jax.agent.navigation import NavParams
from objnav_jax.maps import MapSpec, MapState, init_map

__all__ = ["AgentState", "init_state"]


class AgentState(NamedTuple):
    """One slot's agent state.

    maps            MapState: grid u8 [C, N, M], value / confidence f32 [N, M]
    blocked         bool [N, M]   cells marked by blocked forward moves
    field           f32 [S, S]    geodesic field to the current goal on the coarse crop
                                  (coarse cells, +inf unreachable; S = NavParams.max_size)
    field_origin    i32 [2]       coarse cell of the crop's top-left corner
    goal            f32 [2]       fine (row, col) of the current goal (frontier point or agent)
    target_channel  i32 []        map channel of the episode's goal category
    explored_box    i32 [4]       fine (row_min, col_min, row_max, col_max) of explored cells
    target_seen     bool []       a cell of the target channel has been mapped
    """

    maps: MapState
    blocked: jnp.ndarray
    field: jnp.ndarray
    field_origin: jnp.ndarray
    goal: jnp.ndarray
    target_channel: jnp.ndarray
    explored_box: jnp.ndarray
    target_seen: jnp.ndarray


@partial(jax.jit, static_argnums=(0, 1))
def init_state(spec: MapSpec, nav: NavParams, target_channel: jnp.ndarray) -> AgentState:
    """A fresh episode's state; ``target_channel`` i32 [] is the goal category's map channel."""
    c = jnp.array([spec.rows // 2, spec.cols // 2], jnp.int32)
    return AgentState(
        maps=init_map(spec),
        blocked=jnp.zeros((spec.rows, spec.cols), jnp.bool_),
        field=jnp.full((nav.max_size, nav.max_size), jnp.inf, jnp.float32),
        field_origin=jnp.zeros(2, jnp.int32),
        goal=c.astype(jnp.float32),
        target_channel=jnp.asarray(target_channel, jnp.int32),
        explored_box=jnp.concatenate([c, c]),
        target_seen=jnp.bool_(False),
    )
