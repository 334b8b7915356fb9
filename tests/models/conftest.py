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


@pytest.fixture(scope="session")
def tiny_vlm_dir(tmp_path_factory):
    """A tiny random-weight LLaVA folder built by scripts/make_tiny_vlm.py."""
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "scripts" / "make_tiny_vlm.py"
    spec = importlib.util.spec_from_file_location("make_tiny_vlm", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build_tiny_vlm(tmp_path_factory.mktemp("tiny_vlm"))


@pytest.fixture(scope="session")
def tiny_vlm(tiny_vlm_dir):
    from objnav_jax.models.transformers_vlm import TransformersVlm

    return TransformersVlm(str(tiny_vlm_dir), max_new_tokens=12)


@pytest.fixture
def map_images():
    """Two distinct uint8 [64, 64, 3] map images and three candidate points (x, y)."""
    import numpy as np

    rng = np.random.default_rng(0)
    sem = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    val = np.zeros((64, 64, 3), np.uint8)
    val[:, 32:] = 200
    return sem, val, [(10.0, 12.0), (40.0, 50.0), (60.0, 5.0)]


@pytest.fixture(scope="session")
def tiny_detector_dirs(tmp_path_factory):
    """{backend: folder} of the tiny random-weight Mask2Former and OWLv2 built by
    scripts/make_tiny_detectors.py."""
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "scripts" / "make_tiny_detectors.py"
    spec = importlib.util.spec_from_file_location("make_tiny_detectors", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build_tiny_detectors(tmp_path_factory.mktemp("tiny_detectors"))
