"""The evaluation job: an episode whose environment raises is recorded as an error and the run
goes on; Ctrl-C leaves a valid episodes.jsonl that --resume completes; the output files."""

from __future__ import annotations

import json

from objnav_jax.cli import main
from objnav_jax.eval import runner
from objnav_jax.eval.results import episode_key, read_records
from objnav_jax.eval.runner import BatchEvaluator
from objnav_jax.sim import load_episodes
from objnav_jax.sim.procedural.env import ProceduralEnv
from tests.agent.small import SMALL, small_config

RUN = ("dataset.seed=23", "sim.max_steps=40")


class _SlotFailure(RuntimeError):
    def __init__(self, slot: int):
        super().__init__(f"simulated failure in slot {slot}")
        self.slots = [slot]


def _failing_env(bad_episode: str, after_steps: int, exc=None):
    """ProceduralEnv whose step raises once the slot holding ``bad_episode`` took
    ``after_steps`` steps (``_SlotFailure``, or ``exc`` for all slots)."""

    class FailingEnv(ProceduralEnv):
        def reset_slots(self, slots, episodes):
            super().reset_slots(slots, episodes)
            self.held = getattr(self, "held", {})
            for s, e in zip(slots, episodes):
                self.held[s] = [e.episode_id, 0]

        def step(self, actions):
            for s, h in self.held.items():
                h[1] += 1
                if h[0] == bad_episode and h[1] > after_steps:
                    raise exc if exc is not None else _SlotFailure(s)
            return super().step(actions)

    return lambda cfg, n=None: FailingEnv(cfg, n or cfg.sim.num_envs)


def test_raising_environment_records_error_and_run_goes_on(monkeypatch):
    cfg = small_config("nearest", *RUN, "eval.max_episode_tries=2")
    episodes = load_episodes(cfg)[:3]
    bad = episodes[1].episode_id
    monkeypatch.setattr(runner, "make_env", _failing_env(bad, 5))
    records = list(BatchEvaluator(cfg, num_envs=2).run(episodes))
    assert sorted(r["episode_id"] for r in records) == sorted(e.episode_id for e in episodes)
    failed = [r for r in records if r["episode_id"] == bad][0]
    assert failed["failure_reason"].startswith("error: _SlotFailure: simulated failure")
    assert failed["tries"] == 2 and not failed["success"] and failed["spl"] == 0.0
    for r in records:
        if r["episode_id"] != bad:
            assert not (r["failure_reason"] or "").startswith("error")
            assert len(r["trajectory"]) == r["num_steps"] + 1


def test_ctrl_c_leaves_valid_file_and_resume_completes_it(monkeypatch, tmp_path):
    out = tmp_path / "run"
    args = ["eval", "--config", "configs/selectors/frontier_nearest.yaml", "--out", str(out), "--episodes", "4"]
    for s in SMALL + list(RUN):
        args += ["--set", s]
    cfg = small_config("nearest", *RUN, "dataset.max_episodes=4")
    episodes = load_episodes(cfg)
    assert len(episodes) == 4
    # the third episode's env "gets Ctrl-C" after 30 of its steps
    monkeypatch.setattr(runner, "make_env", _failing_env(episodes[2].episode_id, 30, KeyboardInterrupt()))
    assert main(args) == 130
    first = read_records(out / "episodes.jsonl")
    assert 0 < len(first) < 4  # valid lines, finished episodes only
    assert json.loads((out / "summary.json").read_text())["episodes"] == len(first)
    monkeypatch.setattr(runner, "make_env", lambda c, n=None: ProceduralEnv(c, n or c.sim.num_envs))
    assert main(args) == 2  # an existing file without --resume is refused
    assert main(args + ["--resume"]) == 0
    records = read_records(out / "episodes.jsonl")
    keys = [episode_key(r) for r in records]
    assert sorted(keys) == sorted(episode_key(e) for e in episodes) and len(set(keys)) == 4
    assert records[: len(first)] == first
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 4 and summary["config"]["agent"]["selector"] == "nearest"
    assert set(summary) >= {"success_rate", "spl", "soft_spl", "distance_to_goal", "per_category",
                            "failure_reasons", "env_steps", "wall_s", "env_steps_per_s"}
    assert "| 4 |" in (out / "summary.md").read_text()
    assert "selector: nearest" in (out / "config.yaml").read_text()
    assert list((out / "pictures").glob("0000_*.png"))
    r = records[0]
    assert set(r) >= {"episode_id", "scene_id", "object_category", "success", "spl", "soft_spl",
                      "distance_to_goal", "geodesic_distance", "num_steps", "path_length", "stop_called",
                      "collisions", "failure_reason", "vlm_calls", "vlm_fallbacks", "wall_s", "trajectory",
                      "distance_to_goal_trace"}


def test_an_exception_while_slots_start_loses_no_episode(monkeypatch):
    """observe() raising while new episodes start (after their reset, before they run): each of
    them fails one try and runs again; none is dropped, none is recorded twice."""

    class FlakyStartEnv(ProceduralEnv):
        resets = 0

        def reset_slots(self, slots, episodes):
            super().reset_slots(slots, episodes)
            FlakyStartEnv.resets += 1
            self.flaky = FlakyStartEnv.resets == 2  # the second fill breaks once

        def observe(self):
            if getattr(self, "flaky", False):
                self.flaky = False
                raise RuntimeError("renderer lost while starting episodes")
            return super().observe()

    cfg = small_config("nearest", *RUN, "eval.max_episode_tries=2")
    episodes = load_episodes(cfg)[:4]
    monkeypatch.setattr(runner, "make_env", lambda c, n=None: FlakyStartEnv(c, n or c.sim.num_envs))
    records = list(BatchEvaluator(cfg, num_envs=2).run(episodes))
    keys = [episode_key(r) for r in records]
    assert sorted(keys) == sorted(episode_key(e) for e in episodes) and len(set(keys)) == 4
    assert max(r["tries"] for r in records) == 2
    assert not any((r["failure_reason"] or "").startswith("error") for r in records)
