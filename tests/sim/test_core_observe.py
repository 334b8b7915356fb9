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
    assert not np.asarray(views.semantic).any() and not np.asarray(views.instance).any()


def test_every_image_leaves_the_conditional_as_an_array():
    """Each image is a result of observe's conditional in the compiled program, so consumers
    read it instead of recomputing the pixel stage (an image that a branch passes through
    unchanged is forwarded out of it and fused into every consumer: semantic and instance were,
    0.6 ms per slot-step in the jitted rollout)."""
    params, state = _slot()

    def consumers(s):
        views, _ = core.observe(params, s)
        return views.depth.sum(), (views.semantic == 3).sum(), (views.semantic == 4).any(), (views.instance > 0).sum()

    hlo = jax.jit(consumers).lower(state).compile().as_text()
    h, w = np.shape(jax.jit(lambda s: core.observe(params, s)[0].depth)(state))
    results = [line.split("conditional(")[0] for line in hlo.splitlines() if " conditional(" in line]
    images = [r.count(f"[{h},{w}]") for r in results]
    assert max(images, default=0) == 3, results
