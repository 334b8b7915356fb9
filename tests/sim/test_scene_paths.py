"""Where a scene_id lives on disk (sim.scene_paths), the scene dataset config habitat-sim gets,
and the renderer device chosen when no NVIDIA device node exists."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from objnav_jax.config import load_config
from objnav_jax.sim.habitat.settings import habitat_settings, renderer_device_id
from objnav_jax.sim.procedural.env import procedural_scene_file
from objnav_jax.sim.scene_paths import (
    dataset_root,
    locate_scene,
    resolve_scene_path,
    root_scene_dataset_config,
)

SUFFIX = ".scene_dataset_config.json"


def _touch(path: Path, text: str = "{}") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _habitat_lab_join(scene_id: str, scenes_dir: str) -> str:
    """habitat-lab ObjectNavDatasetV1.from_json with a non-empty scenes_dir, written out."""
    return os.path.join(scenes_dir, scene_id.removeprefix("data/scene_datasets/"))


@pytest.mark.parametrize("scene_id", [
    "data/scene_datasets/hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb",
    "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb",
    "mp3d/x/data/scene_datasets/y.glb",  # the prefix only counts at the start
    "scenes/home/home.glb",
])
def test_resolve_scene_path_follows_habitat_lab(scene_id):
    """A leading data/scene_datasets/ is dropped and the rest joined to scenes_dir, as habitat-lab does."""
    for scenes_dir in ("data/scene_datasets", "/data/hm3d_root", "rel/dir/"):
        assert resolve_scene_path(scene_id, scenes_dir) == _habitat_lab_join(scene_id, scenes_dir)
    assert resolve_scene_path("data/scene_datasets/a/b.glb", "/s") == "/s/a/b.glb"


def test_resolve_scene_path_keeps_absolute_ids_and_empty_scenes_dir():
    """An absolute scene_id is kept (as os.path.join does in habitat-lab) and an empty scenes_dir keeps the id as written."""
    assert resolve_scene_path("/abs/scenes/x.glb", "data/scene_datasets") == "/abs/scenes/x.glb"
    assert resolve_scene_path("/data/scene_datasets/x.glb", "/root") == "/data/scene_datasets/x.glb"
    assert resolve_scene_path("hm3d/x.glb", "") == "hm3d/x.glb"
    assert resolve_scene_path("data/scene_datasets/hm3d/x.glb", "") == "data/scene_datasets/hm3d/x.glb"


def test_dataset_root_is_the_nearest_ancestor_with_a_config(tmp_path):
    """dataset_root finds the nearest folder above the episode file holding a *.scene_dataset_config.json, None without one."""
    ep = _touch(tmp_path / "ds" / "objectnav" / "val" / "val.json.gz", "")
    assert dataset_root(ep) is None
    assert dataset_root("") is None
    _touch(tmp_path / "ds" / f"homes{SUFFIX}")
    assert dataset_root(ep) == (tmp_path / "ds").resolve()
    assert dataset_root(str(ep)) == (tmp_path / "ds").resolve()
    _touch(tmp_path / "ds" / "objectnav" / f"inner{SUFFIX}")
    assert dataset_root(ep) == (tmp_path / "ds" / "objectnav").resolve()  # the nearest one
    # a file that only looks alike does not count
    other = _touch(tmp_path / "b" / "c" / "ep.json.gz", "")
    _touch(tmp_path / "b" / "scene_dataset_config.json.bak")
    assert dataset_root(other) is None


def test_root_scene_dataset_config(tmp_path):
    """root_scene_dataset_config is the root's only config, "" with two configs or no root."""
    ep = _touch(tmp_path / "ds" / "objectnav" / "val" / "val.json.gz", "")
    assert root_scene_dataset_config(ep) == ""
    assert root_scene_dataset_config("") == ""
    one = _touch(tmp_path / "ds" / f"a{SUFFIX}")
    assert Path(root_scene_dataset_config(ep)) == one.resolve()
    _touch(tmp_path / "ds" / f"b{SUFFIX}")
    assert root_scene_dataset_config(ep) == ""


def test_locate_scene_prefers_scenes_dir_then_dataset_root(tmp_path):
    """locate_scene takes the file under scenes_dir if it is there, else under the dataset root, else the scenes_dir path."""
    sid = "scenes/home/home.glb"
    root = tmp_path / "ds"
    ep = _touch(root / "objectnav" / "val" / "val.json.gz", "")
    _touch(root / f"homes{SUFFIX}")
    scenes_dir = tmp_path / "scenes_dir"
    missing = str(scenes_dir / sid)
    assert locate_scene(sid, str(scenes_dir), ep) == missing  # nowhere: the scenes_dir path
    in_root = _touch(root / sid, "")
    assert Path(locate_scene(sid, str(scenes_dir), ep)).resolve() == in_root.resolve()
    in_dir = _touch(scenes_dir / sid, "")
    assert locate_scene(sid, str(scenes_dir), ep) == str(in_dir)
    # with the habitat-lab prefix, scenes_dir still sees it without the prefix
    assert locate_scene("data/scene_datasets/" + sid, str(scenes_dir), ep) == str(in_dir)
    # no dataset root: only scenes_dir counts
    lone = _touch(tmp_path / "lone" / "ep.json.gz", "")
    other = "scenes/home/other.glb"
    assert locate_scene(other, str(scenes_dir), lone) == str(scenes_dir / other)
    assert locate_scene("x.glb", str(scenes_dir), "") == str(scenes_dir / "x.glb")


def test_procedural_scene_file_uses_the_npz_beside_the_glb(tmp_path):
    """procedural_scene_file of an exported .glb scene id is the .npz beside it under the dataset root."""
    root = tmp_path / "ds"
    ep = _touch(root / "objectnav" / "val" / "val.json.gz", "")
    _touch(root / f"homes{SUFFIX}")
    glb = _touch(root / "scenes" / "h" / "h.glb", "")
    cfg = load_config(None, [f"dataset.path={ep}", f"sim.scenes_dir={tmp_path / 'nowhere'}"])
    assert procedural_scene_file("scenes/h/h.glb", cfg).resolve() == glb.with_suffix(".npz").resolve()


def test_habitat_settings_scene_dataset_config(tmp_path):
    """habitat_settings uses the dataset root's config when sim.scene_dataset_config is empty and keeps an explicit one."""
    root = tmp_path / "ds"
    ep = _touch(root / "objectnav" / "val" / "val.json.gz", "")
    cfg = load_config(None, [f"dataset.path={ep}", "sim.scene_dataset_config="])
    assert habitat_settings(cfg).scene_dataset_config_file == "default"  # no root config yet
    found = _touch(root / f"homes{SUFFIX}")
    s = habitat_settings(cfg)
    assert Path(s.scene_dataset_config_file).resolve() == found.resolve()
    assert s.dataset_path == str(ep)
    explicit = str(tmp_path / f"elsewhere{SUFFIX}")
    cfg2 = load_config(None, [f"dataset.path={ep}", f"sim.scene_dataset_config={explicit}"])
    assert habitat_settings(cfg2).scene_dataset_config_file == explicit
    _touch(root / f"second{SUFFIX}")  # two configs: the root cannot choose
    assert habitat_settings(cfg).scene_dataset_config_file == "default"


def test_renderer_device_id(tmp_path):
    """Without a device node matching the pattern a CUDA request becomes -1 (EGL device 0); with one it is kept."""
    pattern = str(tmp_path / "nvidia[0-9]*")
    assert renderer_device_id(0, device_nodes=pattern) == -1
    assert renderer_device_id(3, device_nodes=pattern) == -1
    assert renderer_device_id(-1, device_nodes=pattern) == -1
    (tmp_path / "nvidiactl").write_text("")  # not a GPU node: does not match
    assert renderer_device_id(0, device_nodes=pattern) == -1
    (tmp_path / "nvidia0").write_text("")
    assert renderer_device_id(0, device_nodes=pattern) == 0
    assert renderer_device_id(1, device_nodes=pattern) == 1
    assert renderer_device_id(-1, device_nodes=pattern) == -1
