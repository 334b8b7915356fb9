"""The detector label table (models/detection_labels.py): COCO / LVIS / query names to ours."""

from __future__ import annotations

import numpy as np
import pytest

from objnav_jax.categories import CATEGORIES, category_id
from objnav_jax.models.detection_labels import (
    DETECTOR_NAMES,
    QUERY_NAMES,
    label_category,
    label_lookup,
    query_texts,
)


@pytest.mark.parametrize("name, ours", [
    ("couch", "sofa"), ("potted plant", "plant"), ("tv", "tv_monitor"), ("dining table", "table"),
    ("chair", "chair"), ("bed", "bed"), ("toilet", "toilet"), ("sink", "sink"), ("refrigerator", "refrigerator"),
    ("table-merged", "table"), ("cabinet-merged", "cabinet"), ("counter", "counter"), ("shelf", "bookshelf"),
    ("television_set", "tv_monitor"), ("Potted-Plant", "plant"), ("tv_monitor", "tv_monitor"), ("armchair", "chair"),
])
def test_detector_names_map_to_ours(name, ours):
    assert label_category(name) == category_id(ours)


@pytest.mark.parametrize("name", ["person", "wall-other-merged", "banner", "dog", "", "tv stand"])
def test_unknown_names_are_label_zero(name):
    assert label_category(name) == 0


def test_every_table_entry_is_one_of_ours():
    assert set(DETECTOR_NAMES.values()) <= set(CATEGORIES)
    assert set(QUERY_NAMES) == set(CATEGORIES)


def test_the_queries_come_back_through_the_same_table():
    texts, ids = query_texts()
    assert len(texts) == len(CATEGORIES) == len(ids) and len(set(texts)) == len(texts)
    assert ids.tolist() == [category_id(c) for c in CATEGORIES]  # each query labels its own category
    assert "a photo of a couch" in texts and "a photo of a tv" in texts


def test_lookup_of_a_model_label_list():
    lut = label_lookup({0: "person", 1: "couch", 3: "tv", 2: "wall-other-merged"})
    assert lut.dtype == np.int32
    assert lut.tolist() == [0, category_id("sofa"), 0, category_id("tv_monitor")]
