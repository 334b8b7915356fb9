"""Episode categories from the datasets' own vocabularies map onto the map's channels."""

import pytest

from objnav_jax.agent.params import target_channel
from objnav_jax.categories import category_id
from objnav_jax.maps import CATEGORY_OFFSET
from objnav_jax.sim.types import EpisodeError


@pytest.mark.parametrize("name, ours", [("sofa", "sofa"), ("couch", "sofa"), ("tv", "tv_monitor"),
                                        ("potted plant", "plant"), ("toilet", "toilet")])
def test_dataset_names_map_to_our_categories(name, ours):
    assert target_channel(name) == CATEGORY_OFFSET + category_id(ours) - 1


def test_unknown_category_is_a_one_line_episode_error():
    with pytest.raises(EpisodeError, match="'spaceship' maps to none"):
        target_channel("spaceship")


def test_an_hssd_spelled_episode_runs_with_a_model_selector():
    """HSSD's ``tv`` reaches the models as ``tv_monitor`` (their target descriptions and prompts use
    our names): the lm selector runs the episode instead of stopping at 'unknown categories'."""
    import dataclasses

    from objnav_jax.eval.runner import BatchEvaluator
    from objnav_jax.sim import load_episodes
    from tests.agent.small import small_config

    cfg = small_config("lm", "sim.max_steps=12", "sim.num_envs=1")
    episode = next(e for e in load_episodes(cfg) if e.object_category == "tv_monitor")
    tv = dataclasses.replace(episode, object_category="tv")
    evaluator = BatchEvaluator(cfg)
    try:
        (record,) = evaluator.run([tv])
    finally:
        evaluator.close()
    assert record["object_category"] == "tv" and record["num_steps"] > 0
    assert not (record["failure_reason"] or "").startswith("error")
