"""The one label table of the detector backends: detector names -> our category ids, and the
text queries of the open-vocabulary detector.

* ``DETECTOR_NAMES``: the names a detector gives (COCO things, COCO panoptic "stuff", a few
  LVIS names, as Detic speaks them) that differ from ours; our 16 names and the dataset aliases
  of :mod:`objnav_jax.categories` are looked up after it. Names are compared after
  ``categories.normalize_name`` (lower case, ``_``/``-`` as spaces).
* ``QUERY_NAMES``: the text the open-vocabulary detector is asked for, one per category of
  ours; each maps back to its category through the same table (a test checks it).

Every other name (``person``, ``wall-other-merged``, ...) is unknown: its detections are
dropped (label 0) and counted (``unknown_labels`` of the model server's ``detect`` stats).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from objnav_jax.categories import CATEGORIES, category_for_name, category_id, normalize_name

__all__ = ["DETECTOR_NAMES", "QUERY_NAMES", "QUERY_TEMPLATE", "label_category", "label_lookup", "query_texts"]

DETECTOR_NAMES: dict[str, str] = {
    # COCO things (80 classes) that are ours under another name
    "couch": "sofa",
    "potted plant": "plant",
    "tv": "tv_monitor",
    "dining table": "table",
    # COCO panoptic stuff (the 53 merged classes of the panoptic checkpoints)
    "table-merged": "table",
    "cabinet-merged": "cabinet",
    "counter": "counter",
    "shelf": "bookshelf",
    # LVIS names (Detic's vocabulary)
    "television set": "tv_monitor",
    "sofa bed": "sofa",
    "flowerpot": "plant",
    "bunk bed": "bed",
    "toilet seat": "toilet",
    "bookcase": "bookshelf",
    "armoire": "wardrobe",
    "cupboard": "cabinet",
}

# our category -> what the open-vocabulary detector is asked for (the COCO / everyday word)
QUERY_NAMES: dict[str, str] = {
    "chair": "chair",
    "bed": "bed",
    "plant": "potted plant",
    "toilet": "toilet",
    "tv_monitor": "tv",
    "sofa": "couch",
    "table": "table",
    "sink": "sink",
    "bathtub": "bathtub",
    "nightstand": "nightstand",
    "cabinet": "cabinet",
    "counter": "counter",
    "refrigerator": "refrigerator",
    "desk": "desk",
    "bookshelf": "bookshelf",
    "wardrobe": "wardrobe",
}
QUERY_TEMPLATE = "a photo of a {}"  # OWL-ViT / OWLv2's prompt form

_DETECTOR: dict[str, int] = {normalize_name(k): category_id(v) for k, v in DETECTOR_NAMES.items()}


def label_category(name: str) -> int:
    """Our category id (1..16) of a detector's label name, 0 when it is none of ours."""
    key = normalize_name(name)
    return _DETECTOR.get(key) or category_for_name(key)


def label_lookup(id2label: Mapping[int, str]) -> np.ndarray:
    """i32 [max id + 1]: our category id of each of a model's label ids (0: unknown)."""
    size = max((int(i) for i in id2label), default=-1) + 1
    out = np.zeros(size, np.int32)
    for i, name in id2label.items():
        out[int(i)] = label_category(str(name))
    return out


def query_texts() -> tuple[list[str], np.ndarray]:
    """The open-vocabulary queries, one per category in ``CATEGORIES`` order, and i32 [Q]: the
    category id each query's detections get."""
    texts = [QUERY_TEMPLATE.format(QUERY_NAMES[c]) for c in CATEGORIES]
    ids = np.array([label_category(QUERY_NAMES[c]) for c in CATEGORIES], np.int32)
    return texts, ids
