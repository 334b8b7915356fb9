"""Episode categories from the datasets' own vocabularies map onto the map's channels."""

import pytest

from objnav_jax.agent.loop import _target_category_id
from objnav_jax.categories import category_id
from objnav_jax.sim.types import EpisodeError


@pytest.mark.parametrize("name, ours", [("sofa", "sofa"), ("couch", "sofa"), ("tv", "tv_monitor"),
                                        ("potted plant", "plant"), ("toilet", "toilet")])
def test_dataset_names_map_to_our_categories(name, ours):
    assert _target_category_id(name) == category_id(ours)


def test_unknown_category_is_a_one_line_episode_error():
    with pytest.raises(EpisodeError, match="'gym_equipment' maps to none"):
        _target_category_id("gym_equipment")
