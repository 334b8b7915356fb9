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
    with pytest.raises(EpisodeError, match="'gym_equipment' maps to none"):
        target_channel("gym_equipment")
