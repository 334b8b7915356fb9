"""The habitat-sim backend without the simulator: settings, annotations, conversion, floors,
and dataset loading on files in the real HM3D layout."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from objnav_jax.categories import CATEGORY_TO_ID
from objnav_jax.config import load_config
from objnav_jax.sim import load_episodes
from objnav_jax.sim.episodes import is_multi_floor
from objnav_jax.sim.habitat.convert import (
    convert_depth,
    convert_rgb,
    convert_semantic,
    distance_to_footprints,
    episode_pose,
    quat_rotate,
)
from objnav_jax.sim.habitat.semantics import (
    canonical_name,
    category_for_name,
    category_lookup,
    parse_category_mapping_tsv,
    parse_hm3d_semantic_txt,
    parse_hssd_lexicon,
    parse_mp3d_house,
)
from objnav_jax.sim.habitat.settings import habitat_settings, renderer_device_id, resolve_scene_path
from objnav_jax.sim.types import (
    ACTION_MOVE_FORWARD,
    ACTION_TURN_LEFT,
    ACTION_TURN_RIGHT,
    Episode,
    EpisodeError,
    ObjectGoal,
)

REPO = Path(__file__).resolve().parents[2]
C = CATEGORY_TO_ID

# habitat-lab habitat/config/benchmark/nav/objectnav/objectnav_hm3d.yaml (the habitat: part),
# task/objectnav.yaml's success distance and the structured-config defaults it relies on.
OBJECTNAV_HM3D_YAML = """
habitat:
  environment:
    max_episode_steps: 500
  simulator:
    turn_angle: 30
    agents:
      main_agent:
        sim_sensors:
          rgb_sensor:
            width: 640
            height: 480
            hfov: 79
            position: [0, 0.88, 0]
          depth_sensor:
            width: 640
            height: 480
            hfov: 79
            min_depth: 0.5
            max_depth: 5.0
            position: [0, 0.88, 0]
        height: 0.88
        radius: 0.18
    habitat_sim_v0:
      gpu_device_id: 0
      allow_sliding: False
"""
HABITAT_LAB_DEFAULTS = {"forward_step_size": 0.25, "max_climb": 0.2, "max_slope": 45.0, "success_distance": 0.1}


def test_settings_match_objectnav_hm3d_yaml() -> None:
    ref = yaml.safe_load(OBJECTNAV_HM3D_YAML)["habitat"]
    agent = ref["simulator"]["agents"]["main_agent"]
    rgb, depth = agent["sim_sensors"]["rgb_sensor"], agent["sim_sensors"]["depth_sensor"]
    cfg = load_config(REPO / "configs" / "hm3d.yaml")
    s = habitat_settings(cfg)
    assert cfg.sim.max_steps == ref["environment"]["max_episode_steps"]
    assert cfg.eval.success_distance_m == HABITAT_LAB_DEFAULTS["success_distance"]
    assert s.allow_sliding is ref["simulator"]["habitat_sim_v0"]["allow_sliding"] is False
    assert cfg.sim.gpu_device_id == ref["simulator"]["habitat_sim_v0"]["gpu_device_id"]
    assert s.gpu_device_id == renderer_device_id(cfg.sim.gpu_device_id)  # -1 where no NVIDIA GPU
    assert (s.agent_height, s.agent_radius) == (agent["height"], agent["radius"])
    assert (s.navmesh.agent_radius, s.navmesh.agent_height) == (agent["radius"], agent["height"])
    assert (s.navmesh.agent_max_climb, s.navmesh.agent_max_slope) == (
        HABITAT_LAB_DEFAULTS["max_climb"],
        HABITAT_LAB_DEFAULTS["max_slope"],
    )
    assert [x.sensor_type for x in s.sensors] == ["COLOR", "DEPTH", "SEMANTIC"]
    for sensor in s.sensors:
        assert sensor.resolution == (rgb["height"], rgb["width"])  # habitat-sim order [H, W]
        assert sensor.position == tuple(float(v) for v in rgb["position"])
        assert sensor.hfov_deg == rgb["hfov"] and sensor.sensor_subtype == "PINHOLE"
    assert (s.min_depth_m, s.max_depth_m) == (depth["min_depth"], depth["max_depth"])
    assert [(a.action_id, a.name, a.amount) for a in s.actions] == [
        (ACTION_MOVE_FORWARD, "move_forward", HABITAT_LAB_DEFAULTS["forward_step_size"]),
        (ACTION_TURN_LEFT, "turn_left", ref["simulator"]["turn_angle"]),
        (ACTION_TURN_RIGHT, "turn_right", ref["simulator"]["turn_angle"]),
    ]  # habitat-lab's action keys 1, 2, 3 (0 = stop never reaches habitat-sim)
    assert s.scene_dataset_config_file.endswith("hm3d_annotated_basis.scene_dataset_config.json")


def test_settings_follow_config_overrides() -> None:
    cfg = load_config(REPO / "configs" / "mp3d.yaml", ["sim.width=320", "sim.height=240", "sim.turn_angle_deg=15"])
    s = habitat_settings(cfg)
    assert s.sensors[0].resolution == (240, 320)
    assert s.actions[1].amount == 15.0 and s.actions[2].amount == 15.0
    assert s.scene_dataset_config_file == "default"  # habitat-lab's default scene dataset


@pytest.mark.parametrize("name", ["hm3d", "hssd", "mp3d"])
def test_habitat_configs_run_the_papers_method(name: str) -> None:
    cfg = load_config(REPO / "configs" / f"{name}.yaml")
    assert cfg.sim.backend == "habitat" and cfg.agent.selector == "vlm" and cfg.vlm.model
    assert (cfg.sim.width, cfg.sim.height, cfg.sim.hfov_deg, cfg.sim.camera_height_m) == (640, 480, 79.0, 0.88)
    assert cfg.dataset.path.startswith(str(REPO / "data" / "datasets" / "objectnav") + "/")  # beside the repo's configs


def test_resolve_scene_path_like_habitat_lab() -> None:
    assert resolve_scene_path("hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb", "/d/scenes") == (
        "/d/scenes/hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
    )
    assert resolve_scene_path("data/scene_datasets/mp3d/x/x.glb", "/s") == "/s/mp3d/x/x.glb"
    assert resolve_scene_path("/abs/x.glb", "/s") == "/abs/x.glb"


# ----------------------------------------------------------------------------- semantics

HM3D_SEMANTIC_TXT = """HM3D Semantic Annotations
1,8A3F19,"wall",0
2,D7C8C6,"chair",1
3,4F1E9B,"tv",1
4,9E5B2A,"couch",1
5,12AB34,"shelf, with books",2
6,77C0DE,"potted plant",2
12,0B0B0B,"kitchen counter",3
"""


def test_hm3d_semantic_txt() -> None:
    pairs = parse_hm3d_semantic_txt(HM3D_SEMANTIC_TXT, "scene.semantic.txt")
    assert pairs == [
        (1, "wall"), (2, "chair"), (3, "tv"), (4, "couch"), (5, "shelf, with books"), (6, "potted plant"),
        (12, "kitchen counter"),
    ]  # fmt: skip
    table = category_lookup(pairs)
    assert table.dtype == np.int32 and table.shape == (13,)
    assert table.tolist() == [0, 0, C["chair"], C["tv_monitor"], C["sofa"], 0, C["plant"], 0, 0, 0, 0, 0, C["counter"]]


@pytest.mark.parametrize(
    "text, problem",
    [("1,8A3F19,\"wall\",0\n", "not an HM3D semantic file"), ("HM3D Semantic Annotations\n1,XYZ,\"wall\",0\n", "line 2")],
)
def test_hm3d_semantic_txt_errors(text: str, problem: str) -> None:
    with pytest.raises(EpisodeError, match=problem):
        parse_hm3d_semantic_txt(text, "bad.semantic.txt")


# Matterport3D .house: C category_index category_mapping_index category_mapping_name
# mpcat40_index mpcat40_name 0 0 0 0 0;  O object_index region_index category_index px py pz ...
MP3D_HOUSE = """ASCII 1.2
H 2azQ1b91cZZ  b  0 0 0 0 0 3 3 1 0 1  0 0 0 0 0 0 0 0 0 0 0 0
L 0 1 1  0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
R 0 0 0 0 l  0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
C 0 3 chair 3 chair 0 0 0 0 0
C 1 22 tv#monitor 22 tv_monitor 0 0 0 0 0
C 2 1 wall 1 wall 0 0 0 0 0
O 0 0 0 1.0 0.5 2.0 1 0 0 0 1 0 0.3 0.4 0.3 0 0 0 0 0 0 0 0
O 1 0 1 3.0 1.2 1.0 1 0 0 0 1 0 0.6 0.4 0.1 0 0 0 0 0 0 0 0
O 2 0 2 0.0 1.5 0.0 1 0 0 0 1 0 2.0 1.5 0.1 0 0 0 0 0 0 0 0
O 3 0 -1 0.0 0.0 0.0 1 0 0 0 1 0 0.1 0.1 0.1 0 0 0 0 0 0 0 0
"""


def test_mp3d_house() -> None:
    pairs = parse_mp3d_house(MP3D_HOUSE, "2azQ1b91cZZ.house")
    assert pairs == [(0, "chair"), (1, "tv_monitor"), (2, "wall"), (3, "unlabeled")]
    assert category_lookup(pairs).tolist() == [C["chair"], C["tv_monitor"], 0, 0]
    with pytest.raises(EpisodeError, match="unknown category index 7"):
        parse_mp3d_house("O 0 0 7 0 0 0\n", "x.house")
    with pytest.raises(EpisodeError, match="line 1: malformed C"):
        parse_mp3d_house("C 0 3\n", "x.house")


def test_mp3d_house_labels_the_mp3d_goal_categories_beyond_the_sixteen() -> None:
    """A raw ``pillow`` whose mpcat40 category is MP3D's goal ``cushion`` (mpcat40 index 8) reads
    18, our cushion id; ``curtain`` (mpcat40 12, no goal category) stays 0."""
    house = MP3D_HOUSE + "C 3 8 pillow 8 cushion 0 0 0 0 0\nC 4 12 curtain 12 curtain 0 0 0 0 0\n"
    house += "O 4 0 3 1.0 0.5 1.0 1 0 0 0 1 0 0.2 0.2 0.1 0 0 0 0 0 0 0 0\n"
    house += "O 5 0 4 2.0 1.0 0.0 1 0 0 0 1 0 0.5 1.0 0.1 0 0 0 0 0 0 0 0\n"
    pairs = parse_mp3d_house(house, "2azQ1b91cZZ.house")
    assert pairs[-2:] == [(4, "cushion"), (5, "curtain")]
    assert category_lookup(pairs).tolist()[4:] == [C["cushion"], 0] and C["cushion"] == 18


# category_mapping.tsv: tab-separated, empty columns allowed
MP3D_CATEGORY_MAPPING = (
    "index\traw_category\tcategory\tcount\tnyuId\tnyu40id\teigen13id\tnyuClass\tnyu40class\teigen13class\t"
    "ModelNet40\tModelNet10\tShapeNetCore55\tsynsetoffset\twnsynsetid\twnsynsetkey\tmpcat40index\tmpcat40\n"
    "1\twall\twall\t7667\t21\t1\t12\twall\twall\tWall\t\t\t\t\tn04546855\twall.n.01\t1\twall\n"
    "3\tchair\tchair\t4400\t5\t5\t4\tchair\tchair\tChair\tchair\tchair\tchair\t03001627\tn03001627\tchair.n.01\t3\tchair\n"
    "44\tdining chair\tchair\t393\t5\t5\t4\tchair\tchair\tChair\tchair\tchair\tchair\t03001627\tn03001627\tchair.n.01\t3\tchair\n"
    "60\tsectional\tsofa\t100\t83\t6\t9\tsofa\tsofa\tSofa\tsofa\tsofa\tsofa\t04256520\tn04256520\tsofa.n.01\t10\tsofa\n"
)


def test_category_mapping_tsv_resolves_raw_names() -> None:
    raw = parse_category_mapping_tsv(MP3D_CATEGORY_MAPPING, "category_mapping.tsv")
    assert raw == {"wall": "wall", "chair": "chair", "dining chair": "chair", "sectional": "sofa"}
    assert category_for_name("dining chair") == 0
    assert category_for_name("dining chair", raw) == C["chair"]
    assert category_for_name("Sectional", raw) == C["sofa"]
    assert category_lookup([(0, "sectional"), (1, "wall")], raw).tolist() == [C["sofa"], 0]
    with pytest.raises(EpisodeError, match="raw_category and mpcat40"):
        parse_category_mapping_tsv("a\tb\n1\t2\n", "bad.tsv")


def test_hssd_lexicon() -> None:
    text = json.dumps({"classes": [{"name": "couch", "id": 1}, {"name": "potted_plant", "id": 4},
                                   {"name": "tv", "id": 7}, {"name": "air_conditioner", "id": 2}]})  # fmt: skip
    pairs = parse_hssd_lexicon(text, "hssd-hab_semantic_lexicon.json")
    assert category_lookup(pairs).tolist() == [0, C["sofa"], 0, 0, C["plant"], 0, 0, C["tv_monitor"]]
    with pytest.raises(EpisodeError, match="classes"):
        parse_hssd_lexicon('{"objects": []}', "x.json")
    with pytest.raises(EpisodeError, match="not valid JSON"):
        parse_hssd_lexicon("{", "x.json")


@pytest.mark.parametrize(
    "name, category",
    [("tv_monitor", "tv_monitor"), ("TV", "tv_monitor"), ("couch", "sofa"), ("sofa", "sofa"),
     ("potted plant", "plant"), ("Potted_Plant", "plant"), ("night-stand", "nightstand"),
     ("fridge", "refrigerator"), ("bookcase", "bookshelf"), ("curtain", None), ("door", None),
     # MP3D's goal categories beyond the sixteen (ids 17..26)
     ("chest_of_drawers", "chest_of_drawers"), ("dresser", "chest_of_drawers"), ("picture", "picture"),
     ("Gym Equipment", "gym_equipment")],
)  # fmt: skip
def test_documented_name_mapping(name: str, category: str | None) -> None:
    assert category_for_name(name) == (C[category] if category else 0)
    assert canonical_name(name) == category


# ----------------------------------------------------------------------------- conversion


def test_observation_conversion() -> None:
    rgba = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4)
    rgb = convert_rgb(rgba)
    assert rgb.shape == (2, 3, 3) and rgb.dtype == np.uint8 and (rgb == rgba[:, :, :3]).all()
    depth = convert_depth(np.array([[[0.1], [2.0], [9.0], [0.0]]], np.float32), 0.5, 5.0)
    assert depth.shape == (1, 4) and depth.dtype == np.float32
    assert depth.tolist() == [[0.5, 2.0, 5.0, 0.0]]  # 0: habitat-sim saw no surface, no reading
    ids = np.array([[0, 2, 3], [12, 99, 4]], dtype=np.uint32)
    lookup = category_lookup(parse_hm3d_semantic_txt(HM3D_SEMANTIC_TXT, "s"))
    cat, inst = convert_semantic(ids[..., None], lookup)
    assert cat.dtype == inst.dtype == np.int32
    assert cat.tolist() == [[0, C["chair"], C["tv_monitor"]], [C["counter"], 0, C["sofa"]]]
    assert inst.tolist() == ids.tolist()
    with pytest.raises(ValueError, match="depth"):
        convert_depth(np.zeros((2, 2, 2), np.float32), 0.5, 5.0)


def _yaw_q(deg: float) -> np.ndarray:
    """[x, y, z, w] rotation by ``deg`` about +y (a left turn seen from above)."""
    a = math.radians(deg) / 2
    return np.array([0.0, math.sin(a), 0.0, math.cos(a)])


def test_quat_rotate() -> None:
    np.testing.assert_allclose(quat_rotate(_yaw_q(90), np.array([0.0, 0.0, -1.0])), [-1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    "start_yaw, world_move, agent_yaw, expected",
    [
        (0, (0.0, 0.0, -1.0), 0, (1.0, 0.0, 0.0)),  # one metre forward along -z
        (0, (-0.5, 0.0, 0.0), 0, (0.0, 0.5, 0.0)),  # -x is the identity agent's left
        (0, (0.0, 0.0, 0.0), 30, (0.0, 0.0, math.radians(30))),  # turn_left: theta +30 deg
        (90, (-2.0, 0.1, 0.0), 90, (2.0, 0.0, 0.0)),  # start facing -x; height ignored
        (90, (0.0, 0.0, 1.0), 60, (0.0, 1.0, math.radians(-30))),  # +z is its left; turned right
    ],
)
def test_episode_pose_matches_gps_and_compass(start_yaw, world_move, agent_yaw, expected) -> None:
    start = np.array([1.0, 0.2, -3.0])
    pose = episode_pose(start + np.array(world_move), _yaw_q(agent_yaw), start, _yaw_q(start_yaw))
    assert pose.dtype == np.float32
    np.testing.assert_allclose(pose, expected, atol=1e-6)


def test_distance_to_footprints() -> None:
    centers = np.array([[2.0, 0.5, 0.0], [0.0, 0.5, 5.0]])
    halves = np.array([[0.5, 0.5, 0.5], [0.0, 0.0, 0.0]])
    assert distance_to_footprints(np.array([0.0, 0.0, 0.0]), centers, halves) == pytest.approx(1.5)
    assert distance_to_footprints(np.array([2.2, 3.0, 0.1]), centers, halves) == 0.0  # inside, any height
    assert distance_to_footprints(np.array([0.0, 0.0, 3.0]), centers, halves) == pytest.approx(2.0)
    assert distance_to_footprints(np.zeros(3), np.zeros((0, 3)), np.zeros((0, 3))) == math.inf


# ----------------------------------------------------------------------------- floors and data


def _episode(start_y: float, view_ys: list[float], eid: str = "0") -> Episode:
    goal = ObjectGoal("5", "bed", (2.0, max(view_ys) + 0.4, 0.0), tuple((1.5, y, 0.0) for y in view_ys))
    return Episode(eid, "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb", (0.0, start_y, 0.0),
                   (0.0, 0.0, 0.0, 1.0), "bed", (goal,), 3.0, 2.0)  # fmt: skip


def test_multi_floor_on_synthetic_heights() -> None:
    assert not is_multi_floor(_episode(0.05, [0.05, 0.06]), 1.0)
    assert is_multi_floor(_episode(0.05, [2.95, 3.0]), 1.0)  # one storey (2.9 m) up
    assert is_multi_floor(_episode(3.0, [0.05]), 1.0)  # down
    assert not is_multi_floor(_episode(0.05, [2.95, 0.1]), 1.0)  # one view point on the start floor
    assert not is_multi_floor(_episode(0.0, [0.4]), 1.0)  # a step or a ramp is the same floor


def _hm3d_tree(root: Path) -> Path:
    """data/datasets/objectnav/hm3d/v2/val/{val.json.gz, content/<scene>.json.gz} as HM3D ships it."""
    cats = {"chair": 0, "bed": 1, "plant": 2, "toilet": 3, "tv_monitor": 4, "sofa": 5}
    val = root / "data" / "datasets" / "objectnav" / "hm3d" / "v2" / "val"
    (val / "content").mkdir(parents=True)
    with gzip.open(val / "val.json.gz", "wt") as f:
        json.dump({"episodes": [], "category_to_task_category_id": cats,
                   "category_to_scene_annotation_category_id": cats}, f)  # fmt: skip
    for scene, heights in (("TEEsavR23oF", [0.1, 0.1, 3.0]), ("4ok3usBNeis", [0.0])):
        sid = f"hm3d/val/00800-{scene}/{scene}.basis.glb"
        episodes = [
            {"episode_id": str(i), "scene_id": sid,
             "scene_dataset_config": "./data/scene_datasets/hm3d_v0.2/hm3d_annotated_basis.scene_dataset_config.json",
             "additional_obj_config_paths": [], "start_position": [0.5 * i, y, 1.0], "start_rotation": [0, 0, 0, 1],
             "info": {"geodesic_distance": 4.0 + i, "euclidean_distance": 3.0, "closest_goal_object_id": 9},
             "goals": [], "start_room": None, "shortest_paths": None, "object_category": "bed"}
            for i, y in enumerate(heights)
        ]  # fmt: skip
        goals = [{"position": [2.0, 0.5, 2.0], "radius": None, "object_id": 9, "object_name": "bed_9",
                  "object_name_id": None, "object_category": "bed", "room_id": None, "room_name": None,
                  "view_points": [{"agent_state": {"position": [1.5, 0.1, 2.0], "rotation": [0, 0, 0, 1]},
                                   "iou": 0.3}]}]  # fmt: skip
        with gzip.open(val / "content" / f"{scene}.json.gz", "wt") as f:
            json.dump({"episodes": episodes, "category_to_task_category_id": cats,
                       "category_to_scene_annotation_category_id": cats,
                       "goals_by_category": {f"{scene}.basis.glb_bed": goals}}, f)  # fmt: skip
    return val / "val.json.gz"


def test_load_episodes_on_the_real_hm3d_layout(tmp_path: Path) -> None:
    split = _hm3d_tree(tmp_path)
    cfg = load_config(REPO / "configs" / "hm3d.yaml", [f"dataset.path={split}"])
    episodes = load_episodes(cfg)
    assert [(Path(e.scene_id).stem, e.episode_id) for e in episodes] == [
        ("4ok3usBNeis.basis", "0"), ("TEEsavR23oF.basis", "0"), ("TEEsavR23oF.basis", "1"),
        ("TEEsavR23oF.basis", "2"),
    ]  # fmt: skip
    assert [is_multi_floor(e, cfg.dataset.floor_height_m) for e in episodes] == [False, False, False, True]
    kept = load_episodes(load_config(REPO / "configs" / "hm3d.yaml", [f"dataset.path={split}",
                                                                      "dataset.skip_multi_floor=true"]))  # fmt: skip
    assert [e.episode_id for e in kept] == ["0", "0", "1"]
