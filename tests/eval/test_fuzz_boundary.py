"""Bad input at the boundary, fuzzed (hypothesis): episode files, config files and ``--set``
values, observations. Each is a one-line error with exit 2 or a handled, recorded episode:
never a traceback, never a lost or duplicated record. Example counts are small (CI time)."""

from __future__ import annotations

import copy
import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from objnav_jax import cli
from objnav_jax.config import ConfigError, load_config
from objnav_jax.errors import UserError
from objnav_jax.eval import runner
from objnav_jax.eval.results import episode_key, read_records
from objnav_jax.eval.runner import BatchEvaluator
from objnav_jax.sim.episodes import read_episodes
from objnav_jax.sim.procedural.dataset import ensure_dataset
from objnav_jax.sim.procedural.env import ProceduralEnv
from objnav_jax.sim.types import StepResult
from tests.eval.test_run_lock import REPO, TINY, _args

CONFIG = REPO / "configs/procedural.yaml"
_COMMON = {"deadline": None, "suppress_health_check": list(HealthCheck), "derandomize": True, "database": None}
SLOW = settings(max_examples=6, **_COMMON)  # each example is a whole evaluation
FAST = settings(max_examples=60, **_COMMON)


def _one_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in text, text[-2000:]
    return lines[0]


@pytest.fixture(scope="module")
def dataset() -> dict:
    """The tiny built-in dataset file as JSON (its scenes exist under data/)."""
    cfg = load_config(CONFIG, TINY)
    with gzip.open(ensure_dataset(cfg), "rt") as f:
        return json.load(f)


# --------------------------------------------------------------------------- episode files

BAD_VALUES = st.sampled_from([None, "x", "", 3, -1.5, True, [], {}, [1, 2], [float("nan")] * 3, "chair"])
NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6))
EPISODE_FIELDS = ["episode_id", "scene_id", "start_position", "start_rotation", "object_category", "info", "goals"]


@st.composite
def mutated_episode(draw, base: dict) -> dict:
    """``base`` with one or two faults: a field missing or of a wrong type, an unknown category,
    non-finite or far positions, empty goals, a goal without its fields."""
    ep = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 2))):
        kind = draw(st.sampled_from(["drop", "type", "category", "position", "goals", "goal_field", "info"]))
        if kind == "drop":
            ep.pop(draw(st.sampled_from(EPISODE_FIELDS)), None)
        elif kind == "type":
            ep[draw(st.sampled_from(EPISODE_FIELDS))] = draw(BAD_VALUES)
        elif kind == "category":
            ep["object_category"] = draw(st.sampled_from(["unicorn", "CHAIR", "chair ", "toilet", "0"]))
        elif kind == "position":
            key = draw(st.sampled_from(["start_position", "start_rotation"]))
            n = 3 if key == "start_position" else 4
            ep[key] = [draw(NUMBER) for _ in range(n)]
        elif kind == "goals":
            ep["goals"] = []
        elif kind == "goal_field" and isinstance(ep.get("goals"), list) and ep["goals"]:
            goal = ep["goals"][0]
            if isinstance(goal, dict):
                field = draw(st.sampled_from(["position", "object_id", "view_points", "object_category"]))
                if draw(st.booleans()):
                    goal.pop(field, None)
                else:
                    goal[field] = draw(st.one_of(BAD_VALUES, st.just([draw(NUMBER)] * 3)))
        elif kind == "info":
            ep["info"] = draw(st.sampled_from([{}, {"geodesic_distance": None}, {"geodesic_distance": float("nan")},
                                               {"geodesic_distance": "far"}, None, []]))
    return ep


def _write(path: Path, data: dict) -> Path:
    with gzip.open(path, "wt") as f:
        json.dump(data, f)  # NaN and Infinity as Python's json writes them
    return path


@FAST
@given(data=st.data())
def test_episode_file_parses_or_fails_on_one_line(dataset, tmp_path_factory, data):
    bad = data.draw(mutated_episode(dataset["episodes"][0]))
    path = _write(tmp_path_factory.mktemp("ep") / "e.json.gz", {**dataset, "episodes": [bad, *dataset["episodes"][1:2]]})
    try:
        episodes = read_episodes(path)
    except UserError as err:
        _one_line(str(err))
        return
    assert len(episodes) == 2


@SLOW
@given(data=st.data())
def test_bad_episode_is_a_one_line_error_or_a_recorded_episode(dataset, tmp_path_factory, capsys, data):
    """The whole CLI on a file of one faulty and one good episode: exit 2 with one line (nothing
    run), or exit 0 with each episode recorded once (the faulty one perhaps as an error)."""
    bad = data.draw(mutated_episode(dataset["episodes"][0]))
    tmp = tmp_path_factory.mktemp("ep")
    path = _write(tmp / "e.json.gz", {**dataset, "episodes": [bad, dataset["episodes"][1]]})
    out = tmp / "run"
    code = cli.main(_args(out, overrides=(f"dataset.path={path}", "sim.max_steps=15")))
    err = capsys.readouterr().err
    if code == 2:
        _one_line(err)
        assert not read_records(out / "episodes.jsonl")
        return
    assert code == 0, err[-2000:]
    keys = [episode_key(r) for r in read_records(out / "episodes.jsonl")]
    assert sorted(keys) == sorted({episode_key(e) for e in read_episodes(path)})  # each once, none lost


# --------------------------------------------------------------------------- config and --set

KEYS = ["sim.width", "sim.hfov_deg", "sim.max_steps", "sim.num_envs", "sim.backend", "map.size_cells",
        "map.value_decay", "agent.selector", "agent.stop_distance_m", "eval.max_episode_tries",
        "eval.term_grace_s", "dataset.seed", "ray.num_workers", "vlm.backend", "nosuch.key", "sim.nosuch", "sim"]
SCALAR_TEXT = st.one_of(
    st.sampled_from([".nan", ".inf", "-.inf", "nan", "1e400", "-1", "0", "true", "null", "", "[1, 2]", "{a: 1}",
                     "3.5", "100000000000000000000", "'7'", "value", "nearest", "habitat", "!!binary aGk="]),
    st.text(max_size=12),
)


class _Reached(Exception):
    """The config was accepted and the run would start."""


@FAST
@given(sets=st.lists(st.tuples(st.sampled_from(KEYS), SCALAR_TEXT), max_size=3),
       body=st.one_of(st.none(), st.text(max_size=40), st.dictionaries(
           st.sampled_from(["sim", "map", "agent", "eval", "bogus"]),
           st.one_of(st.none(), st.integers(), st.text(max_size=5),
                     st.dictionaries(st.sampled_from(["width", "max_steps", "selector", "x"]),
                                     st.one_of(st.integers(), st.floats(), st.text(max_size=5), st.none()),
                                     max_size=2)),
           max_size=3)))
def test_config_and_set_values_are_accepted_or_one_line_errors(tmp_path_factory, monkeypatch_module, capsys, sets, body):
    path = tmp_path_factory.mktemp("cfg") / "c.yaml"
    path.write_text(body if isinstance(body, str) else yaml.safe_dump(body))
    argv = ["eval", "--config", str(path), "--out", str(path.parent / "out")]
    for key, text in sets:
        argv += ["--set", f"{key}={text}"]
    try:
        code = cli.main(argv)
    except _Reached:
        cfg = load_config(path, [f"{k}={t}" for k, t in sets])
        for section in ("sim", "map", "agent", "eval", "dataset"):
            for value in vars(getattr(cfg, section)).values():
                assert not (isinstance(value, float) and not math.isfinite(value)), (section, value)
        return
    assert code == 2
    _one_line(capsys.readouterr().err)


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()

    def reached(*a, **k):
        raise _Reached

    mp.setattr(runner, "run_evaluation", reached)
    yield mp
    mp.undo()


def test_non_finite_config_values_are_refused():
    for text in (".nan", ".inf", "-.inf"):
        with pytest.raises(ConfigError, match="finite"):
            load_config(CONFIG, [f"sim.hfov_deg={text}"])


# --------------------------------------------------------------------------- observations

CORRUPTIONS = st.sampled_from(["nan_depth", "inf_depth", "neg_depth", "semantic_high", "semantic_negative",
                               "pose_far", "pose_nan"])


def _corrupting_env(kinds: list[str], seed: int):
    """ProceduralEnv whose observations carry the faults ``kinds`` on random pixels / steps."""
    rng = np.random.default_rng(seed)

    def corrupt(obs):
        depth, semantic, pose = np.array(obs.depth), np.array(obs.semantic), np.array(obs.pose)  # host copies
        mask = rng.random(depth.shape) < 0.2
        for kind in kinds:
            if kind == "nan_depth":
                depth[mask] = np.nan
            elif kind == "inf_depth":
                depth[mask] = np.inf
            elif kind == "neg_depth":
                depth[mask] = -3.0
            elif kind == "semantic_high":
                semantic[mask] = 1000
            elif kind == "semantic_negative":
                semantic[mask] = -7
            elif kind == "pose_far":
                pose[:, :2] += 1e5
            elif kind == "pose_nan" and rng.random() < 0.3:
                pose[:] = np.nan
        return obs._replace(depth=depth, semantic=semantic, pose=pose)

    class CorruptEnv(ProceduralEnv):
        def observe(self):
            return corrupt(super().observe())

        def step(self, actions):
            result = super().step(actions)
            return StepResult(corrupt(result.observation), *result[1:])

    return lambda cfg, n=None: CorruptEnv(cfg, n or cfg.sim.num_envs)


@SLOW
@given(kinds=st.lists(CORRUPTIONS, min_size=1, max_size=2, unique=True), seed=st.integers(0, 2**16))
def test_corrupt_observations_give_one_record_per_episode(kinds, seed):
    cfg = load_config(CONFIG, TINY + ["sim.max_steps=15"])
    episodes = read_episodes(ensure_dataset(cfg))[:3]
    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "make_env", _corrupting_env(kinds, seed))
    try:
        evaluator = BatchEvaluator(cfg, num_envs=2)
        records = list(evaluator.run(episodes))
        evaluator.close()
    finally:
        mp.undo()
    assert sorted(episode_key(r) for r in records) == sorted(episode_key(e) for e in episodes)
    for r in records:
        json.dumps(r, allow_nan=True)  # serialisable
