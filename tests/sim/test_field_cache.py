"""The ground truth's geodesic fields on disk (sim/procedural/field_cache.py): a cached field is
the computed one bit for bit, a bad file is recomputed, ``none`` writes nothing, and the dataset
generator leaves every field an evaluation of its episodes needs."""

from __future__ import annotations

import numpy as np
import pytest

from objnav_jax.config import load_config
from objnav_jax.sim import load_episodes
from objnav_jax.sim.procedural import field_cache
from objnav_jax.sim.procedural import ground_truth as gt
from objnav_jax.sim.procedural.env import ProceduralEnv
from objnav_jax.sim.procedural.field_cache import FieldCache


def _room() -> tuple[np.ndarray, np.ndarray]:
    obstacle = np.zeros((40, 40), bool)
    obstacle[0, :] = obstacle[-1, :] = obstacle[:, 0] = obstacle[:, -1] = True
    obstacle[20, 5:35] = True  # a wall with gaps at both ends
    return obstacle, np.array([[30, 30], [31, 30]], np.int64)


def _no_marching(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("geodesic_field computed although the cache holds it")

    monkeypatch.setattr(field_cache.gt, "geodesic_field", refuse)


def test_a_cached_field_is_the_computed_one(tmp_path, monkeypatch):
    obstacle, goals = _room()
    want = gt.geodesic_field(obstacle, 0.18, goals)
    first = FieldCache(tmp_path).field(obstacle, 0.18, goals)
    assert np.array_equal(first, want) and len(list(tmp_path.glob("*.npz"))) == 1
    _no_marching(monkeypatch)
    again = FieldCache(tmp_path)
    got = again.field(obstacle, 0.18, goals)
    assert got.dtype == np.float32 and np.array_equal(got, want) and again.hits == 1
    with pytest.raises(AssertionError):  # other inputs are another file
        again.field(obstacle, 0.2, goals)


def test_a_torn_file_is_recomputed_and_replaced(tmp_path):
    obstacle, goals = _room()
    cache = FieldCache(tmp_path)
    cache.field(obstacle, 0.18, goals)
    (path,) = tmp_path.glob("*.npz")
    path.write_bytes(path.read_bytes()[:50])
    fresh = FieldCache(tmp_path)
    assert np.array_equal(fresh.field(obstacle, 0.18, goals), gt.geodesic_field(obstacle, 0.18, goals))
    assert fresh.misses == 1 and FieldCache(tmp_path).field(obstacle, 0.18, goals) is not None
    assert not list(tmp_path.glob("*.tmp"))


def test_no_folder_writes_nothing(tmp_path):
    obstacle, goals = _room()
    cache = FieldCache(None)
    cache.field(obstacle, 0.18, goals)
    cache.field(obstacle, 0.18, goals)
    assert cache.misses == 2 and not list(tmp_path.iterdir())


def test_the_generator_leaves_every_field_the_evaluation_needs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = load_config(None, ["dataset.num_scenes=1", "dataset.episodes_per_scene=4", "dataset.seed=4",
                             f"sim.scenes_dir={tmp_path / 'scenes'}", f"sim.ground_truth_cache={tmp_path / 'gt'}"])
    episodes = load_episodes(cfg)  # generates the dataset, and with it the fields
    assert list((tmp_path / "gt").glob("*.npz"))
    _no_marching(monkeypatch)
    env = ProceduralEnv(cfg, 1)
    for ep in episodes:
        env.episode_arrays(ep)
    env.close()
