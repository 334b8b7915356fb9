"""core.observe hands the jitted rollout its images as arrays (computed once), unchanged."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from objnav_jax.sim import load_episodes
from objnav_jax.sim.procedural import core
from objnav_jax.sim.procedural.env import ProceduralEnv
from tests.agent.small import small_config


def _slot():
    cfg = small_config()
    env = ProceduralEnv(cfg, 1)
    try:
        tables, blocked, start, _ = env.episode_arrays(load_episodes(cfg)[0])
    finally:
        env.close()
    return core.sim_params(cfg), core.start_state(tables, blocked, start)


def test_observe_gives_the_pixel_stage_bit_for_bit():
    params, state = _slot()
    views, pose = jax.jit(lambda s: core.observe(params, s))(state)
    direct = jax.jit(lambda s: core.pixels(params, core.records(params, s)))(state)
    for name in ("rgb", "depth", "semantic", "instance"):
        np.testing.assert_array_equal(getattr(views, name), getattr(direct, name), err_msg=name)
    np.testing.assert_array_equal(pose, jax.jit(core.pose)(state))
    assert np.isfinite(np.asarray(views.depth)).all()


def test_observe_of_a_non_finite_pose_sees_nothing():
    params, state = _slot()
    lost = state._replace(agent=state.agent._replace(yaw=jnp.float32(jnp.nan)))
    views, pose = jax.jit(lambda s: core.observe(params, s))(lost)
    assert not np.isfinite(np.asarray(pose)).all()
    assert np.isnan(np.asarray(views.depth)).all()  # fusion ignores NaN depth
