"""Session fixtures: the real bundled sentence embedder and a tiny random-weight LLaVA."""

import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")


@pytest.fixture(scope="session")
def embedder():
    from objnav_jax.models.embedder import SentenceEmbedder

    return SentenceEmbedder(max_batch_size=64)
