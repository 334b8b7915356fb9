"""The real all-MiniLM-L6-v2 embedder (bundled wheel) and the ground-truth captioner."""

import numpy as np
import pytest

from objnav_jax.categories import ALL_CATEGORIES, CATEGORIES, CATEGORY_TO_ID
from objnav_jax.errors import UserError
from objnav_jax.models import FrameSet, GroundTruthCaptioner, describe_labels, load_target_descriptions
from objnav_jax.models.embedder import resolve_embedder_path


def test_matches_sentence_transformers_reference(embedder):
    # sentence-transformers' documented example score for all-MiniLM-L6-v2 is 0.7553
    v = embedder.embed(["A man is eating food.", "A man is eating a piece of bread."])
    assert v.shape == (2, 384) and v.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-5)
    assert float(v[0] @ v[1]) == pytest.approx(0.7553, abs=2e-3)


def test_padding_and_chunking_do_not_change_embeddings(embedder):
    texts = [
        "a bed",
        "A robot observes a bedroom-like scene with a bed, a nightstand and a wardrobe.",
        "",
        "sofa",
    ]
    alone = np.stack([embedder.embed([t])[0] for t in texts])
    old = embedder.max_batch_size
    try:
        embedder.max_batch_size = 3  # two chunks of different padded lengths
        chunked = embedder.embed(texts)
    finally:
        embedder.max_batch_size = old
    np.testing.assert_allclose(chunked, alone, atol=2e-5)
    assert embedder.embed([]).shape == (0, 384)


def test_caption_scores_favour_the_matching_target(embedder):
    targets = load_target_descriptions()
    sem = np.zeros((5, 20, 20), np.int32)
    sem[:, :8] = CATEGORY_TO_ID["bed"]
    sem[:, 8:10, :5] = CATEGORY_TO_ID["nightstand"]
    caption = GroundTruthCaptioner().caption([FrameSet(np.zeros((5, 20, 20, 3), np.uint8), sem)])[0]
    v = embedder.embed([caption, targets["bed"], targets["toilet"], targets["refrigerator"]])
    scores = v[1:] @ v[0]
    assert scores[0] > scores[1] and scores[0] > scores[2]


def test_caption_lists_the_largest_categories_in_category_order_with_room():
    sem = np.zeros((5, 10, 10), np.int32)
    sem[:, :5] = CATEGORY_TO_ID["wardrobe"]
    sem[:, 5:7, :3] = CATEGORY_TO_ID["bed"]
    sem[0, 9, 9] = CATEGORY_TO_ID["chair"]  # 1 pixel of 500: exactly the default min share
    assert describe_labels(sem) == "A robot observes a bedroom-like scene with a chair, a bed and a wardrobe."
    assert (
        describe_labels(sem, min_share=0.01)
        == "A robot observes a bedroom-like scene with a bed and a wardrobe."
    )
    sem2 = np.zeros((1, 10, 10), np.int32)
    sem2[0, :3] = CATEGORY_TO_ID["tv_monitor"]
    sem2[0, 3:4] = CATEGORY_TO_ID["toilet"]
    assert (
        describe_labels(sem2) == "A robot observes a living-room-like scene with a toilet and a tv monitor."
    )
    assert describe_labels(np.zeros((2, 4, 4), np.int32)).endswith("no recognisable objects.")
    sem3 = np.zeros((1, 10, 10), np.int32)  # max_objects keeps the largest shares
    sem3[0, :4], sem3[0, 4:7], sem3[0, 7:9], sem3[0, 9] = (CATEGORY_TO_ID[c] for c in ("sofa", "chair", "bed", "plant"))
    assert describe_labels(sem3, max_objects=2) == "A robot observes a living-room-like scene with a chair and a sofa."


def test_captioner_needs_semantic_frames():
    with pytest.raises(ValueError, match="semantic"):
        GroundTruthCaptioner().caption([FrameSet(np.zeros((1, 4, 4, 3), np.uint8))])


def test_target_description_file_covers_every_category():
    d = load_target_descriptions()
    assert list(d) == list(ALL_CATEGORIES) and all(len(s.split()) > 8 for s in d.values())  # MP3D's extras too


def test_unknown_embedder_path_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="no config.json"):
        resolve_embedder_path(str(tmp_path))
