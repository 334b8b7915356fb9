"""Procedural ObjectNav datasets: scenes under ``cfg.sim.scenes_dir`` plus an episode file.

Sampling follows habitat-lab's generator conventions (habitat/datasets/pointnav/
pointnav_generator.py ``is_compatible_episode``, used for the ObjectNav datasets too):

* goal category: one of HM3D's six goal categories present in the scene (and of the
  ``dataset.extra_categories`` the homes then hold, e.g. MP3D's ``cushion``), uniformly; the
  goals are all instances of it in the scene;
* view points: traversible cells (agent disc of ``sim.agent_radius_m`` fits) within
  ``VIEW_POINT_DIST_M`` of the object's footprint, on a ``VIEW_POINT_STRIDE``-cell lattice
  (10 cm: every point of that region is within 0.071 m of a view point), from which the object
  is seen at ``sim.camera_height_m`` (no wall or taller furniture in between, as habitat's
  generator keeps view points that see the object), at most ``MAX_VIEW_POINTS`` per object;
  success is being within 0.1 m of one (habitat-lab);
* start: a uniformly random cell centre (y = 0) with ``furniture.PASSAGE_RADIUS_M`` of free floor
  around it in the component that reaches every room (not wedged between furniture), from
  which the nearest view point is reachable, geodesic distance in [``MIN_GEODESIC_M``, ``MAX_GEODESIC_M``]; an episode whose
  geodesic / euclidean ratio (euclidean to the nearest view point) is below
  ``RATIO_THRESHOLD`` is kept only with probability ``20 * (ratio - 0.98) ** 2`` (habitat's
  ``_ratio_sample_rate``), so most episodes are not straight lines;
* start rotation: a uniformly random yaw quaternion about +y.

Scene ``k`` of seed ``S`` is ``seed{S}/scene_{k:04d}.npz`` under ``scenes_dir`` (its
``scene_id``; ``seed{S}+cushion/...`` with extra categories), generated from
``SeedSequence([S, k])``; episodes from ``SeedSequence([S, k, 1])``.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from scipy import ndimage

from objnav_jax.categories import GOAL_CATEGORIES, category_list
from objnav_jax.config import Config
from objnav_jax.sim.episodes import write_episodes
from objnav_jax.sim.procedural import ground_truth as gt
from objnav_jax.sim.procedural.field_cache import FieldCache
from objnav_jax.sim.procedural.furniture import PASSAGE_RADIUS_M
from objnav_jax.sim.procedural.scene import generate_scene
from objnav_jax.sim.procedural.scene_io import FORMAT_VERSION, save_scene, scene_generator_version
from objnav_jax.sim.procedural.scene_types import Scene, cell_to_world, world_to_cell
from objnav_jax.sim.types import Episode, ObjectGoal
from objnav_jax.user_cache import cache_dir

__all__ = ["GENERATOR_VERSION", "ensure_dataset", "generate_dataset", "sample_episodes", "scene_id", "scene_seed",
           "scene_with_episodes"]

VIEW_POINT_DIST_M = 1.0
VIEW_POINT_STRIDE = 2  # cells
MAX_VIEW_POINTS = 500
MIN_GEODESIC_M = 1.0
MAX_GEODESIC_M = 30.0
RATIO_THRESHOLD = 1.05
_CANDIDATES = 4096  # start cells tried per episode
GENERATOR_VERSION = 5  # bump when scenes or episodes change for the same seed (5: geodesics on 1.25 cm)


def scene_id(seed: int, k: int, extra: tuple[str, ...] = ()) -> str:
    """The scene file of home ``k`` of ``seed`` (with the ``extra`` categories), under scenes_dir."""
    return f"seed{seed}{''.join('+' + c for c in extra)}/scene_{k:04d}.npz"


def scene_seed(seed: int, k: int) -> int:
    return int(np.random.SeedSequence([seed, k]).generate_state(1)[0])


def _goals(scene: Scene, trav: np.ndarray, category: str, rng: np.random.Generator,
           eye_height_m: float) -> tuple[ObjectGoal, ...]:
    goals = []
    for obj in scene.objects:
        if obj.category != category:
            continue
        cells = gt.view_point_cells(scene, trav, obj, VIEW_POINT_DIST_M, VIEW_POINT_STRIDE, MAX_VIEW_POINTS, rng,
                                    eye_height_m)
        if not len(cells):
            continue
        x, z = cell_to_world(cells[:, 0] + 0.5, cells[:, 1] + 0.5)
        room = scene.rooms[obj.room]
        goals.append(ObjectGoal(
            object_id=str(obj.instance_id),
            object_category=category,
            position=tuple(round(float(v), 4) for v in obj.center_xyz()),
            view_points=tuple((round(float(a), 4), 0.0, round(float(b), 4)) for a, b in zip(x, z)),
            object_name=f"{category}_{obj.instance_id}",
            room_id=str(room.index),
            room_name=room.type,
        ))
    return tuple(goals)


def _view_point_cells(goals: tuple[ObjectGoal, ...]) -> np.ndarray:
    pts = np.array([p for g in goals for p in g.view_points], dtype=np.float64)
    row, col = world_to_cell(pts[:, 0], pts[:, 2])
    return np.stack([row, col], axis=1).astype(np.int64)


def _start_cells(scene: Scene) -> np.ndarray:
    """int [F, 2] (row, col) of the cells with PASSAGE_RADIUS_M of free floor around them, in
    their largest component (the one that reaches every room, furniture._keep_connected)."""
    roomy = gt.traversible(scene, PASSAGE_RADIUS_M)
    labels, count = ndimage.label(roomy)
    if count == 0:
        return np.zeros((0, 2), np.int64)
    main = np.bincount(labels.ravel())[1:].argmax() + 1
    return np.argwhere(labels == main)


def sample_episodes(scene: Scene, sid: str, count: int, radius_m: float, rng: np.random.Generator,
                    id_offset: int = 0, eye_height_m: float = 0.88, fields: FieldCache | None = None,
                    goal_categories: tuple[str, ...] = GOAL_CATEGORIES) -> list[Episode]:
    """``count`` episodes in ``scene`` (fewer only if no goal category admits a start) for the
    ``goal_categories`` it holds; the geodesic fields go through ``fields`` (left on disk for the
    evaluation's ground truth)."""
    fields = fields or FieldCache(None)
    trav = gt.traversible(scene, radius_m)
    present = [c for c in goal_categories if any(o.category == c for o in scene.objects)]
    cache: dict[str, tuple] = {}
    free = _start_cells(scene)
    episodes: list[Episode] = []
    failures = {c: 0 for c in present}
    while len(episodes) < count and present:
        category = present[int(rng.integers(len(present)))]
        if category not in cache:
            goals = _goals(scene, trav, category, rng, eye_height_m)
            field = fields.field(gt.obstacles(scene), radius_m, _view_point_cells(goals)) if goals else None
            cache[category] = (goals, field)
        goals, field = cache[category]
        start = _sample_start(goals, field, free, rng) if goals else None
        if start is None:
            failures[category] += 1
            if not goals or failures[category] >= 3:
                present.remove(category)
            continue
        (sx, sz), geo, euc = start
        yaw = rng.uniform(0.0, 2 * math.pi)
        episodes.append(Episode(
            episode_id=str(id_offset + len(episodes)),
            scene_id=sid,
            start_position=(round(sx, 4), 0.0, round(sz, 4)),
            start_rotation=(0.0, round(math.sin(yaw / 2), 6), 0.0, round(math.cos(yaw / 2), 6)),
            object_category=category,
            goals=goals,
            geodesic_distance=round(geo, 4),
            euclidean_distance=round(euc, 4),
            info={"geodesic_to_euclid_ratio": round(geo / max(euc, 1e-6), 4)},
        ))
    return episodes


def _sample_start(goals, field, free: np.ndarray, rng: np.random.Generator):
    """((x, z), geodesic, euclidean) of an accepted start, or None."""
    cand = free[rng.choice(len(free), size=min(_CANDIDATES, len(free)), replace=False)]
    geo = field[cand[:, 0], cand[:, 1]].astype(np.float64)
    ok = np.isfinite(geo) & (geo >= MIN_GEODESIC_M) & (geo <= MAX_GEODESIC_M)
    if not ok.any():
        return None
    cand, geo = cand[ok], geo[ok]
    x, z = cell_to_world(cand[:, 0] + 0.5, cand[:, 1] + 0.5)
    vp = np.array([(p[0], p[2]) for g in goals for p in g.view_points], dtype=np.float64)
    euc = np.sqrt(((np.stack([x, z], 1)[:, None, :] - vp[None]) ** 2).sum(-1)).min(1)
    ratio = geo / np.maximum(euc, 1e-6)
    keep_prob = np.where(ratio >= RATIO_THRESHOLD, 1.0, 20 * (ratio - 0.98) ** 2)
    accept = rng.random(len(ratio)) < keep_prob
    if not accept.any():
        return None
    i = int(np.argmax(accept))
    return (float(x[i]), float(z[i])), float(geo[i]), float(euc[i])


def generate_dataset(cfg: Config, num_scenes: int, per_scene: int, seed: int, out: Path) -> Path:
    """Write ``num_scenes`` scenes under ``cfg.sim.scenes_dir`` and ``per_scene`` episodes each
    to ``out`` (ObjectNav v1 ``*.json.gz``); returns ``out``. Deterministic in ``seed``."""
    scenes_dir = Path(cfg.sim.scenes_dir)
    episodes: list[Episode] = []
    for k in range(num_scenes):
        sid = scene_id(seed, k, category_list(cfg.dataset.extra_categories))
        scene, found = scene_with_episodes(cfg, seed, k, per_scene, sid, id_offset=len(episodes))
        save_scene(scenes_dir / sid, scene, GENERATOR_VERSION)  # always: a file left by another generator must not survive
        episodes += found
    return write_episodes(Path(out), episodes)


def scene_with_episodes(cfg: Config, seed: int, k: int, per_scene: int, sid: str,
                        id_offset: int = 0) -> tuple[Scene, list[Episode]]:
    """Scene ``k`` of ``seed`` and its ``per_scene`` episodes, which name it ``sid``
    (deterministic in ``seed``, ``k`` and ``dataset.extra_categories``; episode ids count from
    ``id_offset``)."""
    extra = category_list(cfg.dataset.extra_categories)
    scene = generate_scene(scene_seed(seed, k), extra)
    rng = np.random.default_rng(np.random.SeedSequence([seed, k, 1]))
    fields = FieldCache(cache_dir(cfg.sim.ground_truth_cache, "ground_truth"))
    return scene, sample_episodes(scene, sid, per_scene, cfg.sim.agent_radius_m, rng, id_offset=id_offset,
                                  eye_height_m=cfg.sim.camera_height_m, fields=fields,
                                  goal_categories=GOAL_CATEGORIES + extra)


def ensure_dataset(cfg: Config) -> Path:
    """The episode file of ``cfg.dataset`` (num_scenes x episodes_per_scene, seed), generated
    once into ``<sim.scenes_dir>/episodes/<key>/episodes.json.gz`` beside its scenes."""
    d = cfg.dataset
    extra = category_list(cfg.dataset.extra_categories)
    params = (f"{d.seed}-{d.num_scenes}-{d.episodes_per_scene}-{cfg.sim.agent_radius_m}-{cfg.sim.camera_height_m}-"
              f"{GENERATOR_VERSION}-{FORMAT_VERSION}" + "".join("+" + c for c in extra))  # the same key without extras
    key = (f"seed{d.seed}{''.join('+' + c for c in extra)}_k{d.num_scenes}_m{d.episodes_per_scene}_"
           + hashlib.sha1(params.encode()).hexdigest()[:8])
    out = Path(cfg.sim.scenes_dir) / "episodes" / key / "episodes.json.gz"
    # a scene file another generator version wrote (e.g. another checkout's run) means regenerate
    scenes_ok = all(scene_generator_version(Path(cfg.sim.scenes_dir) / scene_id(d.seed, k, extra)) == GENERATOR_VERSION
                    for k in range(d.num_scenes))
    if not (out.is_file() and scenes_ok):
        generate_dataset(cfg, d.num_scenes, d.episodes_per_scene, d.seed, out)
    return out
