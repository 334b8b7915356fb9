"""Evaluation runner: episodes -> batched environments + agent -> one record per episode.

``BatchEvaluator(cfg, num_envs, models).run(episodes)`` keeps B slots busy: a slot whose
episode ends (STOP, ``sim.max_steps``, or an error) is refilled with the next episode at once,
and the finished episode's record is yielded. ``run_evaluation(cfg, out_dir, resume)`` is the
single-process job behind ``objnav-jax eval``: progress bar, ``episodes.jsonl`` (one fsynced
line per episode as it ends), ``summary.json`` / ``summary.md``, ``config.yaml`` and pictures.

Two drivers, one owner of errors: the host loop (the env and ``BatchAgent`` stepped here) and
``agent.rollout=jit`` (eval/jit_runner.py, whole episodes in one compiled call) both take
(episode, index, try) items from one :class:`~objnav_jax.eval.feed.EpisodeFeed`, and every
failure comes back here. An exception from the environment or the agent during a step fails a
try of the episodes of the slots it names (an exception attribute ``slots``), else of every
running episode; an exception in a jitted chunk fails a try of each of its episodes. A failed
try runs again (a fresh environment) up to ``eval.max_episode_tries`` tries in all, then the
episode is recorded with ``failure_reason = "error: <Type>: <message>"``; an episode whose reset
raises a UserError (missing scene, start outside it) is recorded at once. When given
``on_failed_try`` (the Ray workers), each failed try goes to it instead (the driver's ledger
retries). Only a UserError during a step (bad config, missing model) stops the run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from objnav_jax.compile_cache import enable_compile_cache
from objnav_jax.config import Config, dump_config
from objnav_jax.errors import UserError
from objnav_jax.eval.feed import EpisodeFeed, always
from objnav_jax.eval.jit_runner import check_rollout
from objnav_jax.eval.metrics import EpisodeMetrics
from objnav_jax.eval.progress import RunProgress
from objnav_jax.eval.records import episode_record, error_record, error_text
from objnav_jax.eval.results import episode_key
from objnav_jax.eval.summary import finish_run
from objnav_jax.sim import dataset_num_channels, make_env
from objnav_jax.sim.types import Episode

__all__ = ["BatchEvaluator", "run_evaluation"]


@dataclass
class _Running:
    episode: Episode
    index: int  # position in the run's episode list (pictures: the first eval.num_pictures)
    tries: int
    metrics: EpisodeMetrics
    t0: float
    trajectory: list = field(default_factory=list)
    start_pose: list = field(default_factory=list)  # episode frame (x, y, theta) after reset
    poses: list = field(default_factory=list)
    collisions: int = 0
    frames: list = field(default_factory=list)


class BatchEvaluator:
    """Runs episodes on ``num_envs`` slots (default ``cfg.sim.num_envs``) of ``cfg.sim.backend``.

    ``models`` is the ModelClient; when None and the run needs one (a model selector, or
    ``detection.mode=model``: ``agent.detection.needs_model_server``), ``build_models(cfg)``
    is built on first use and closed by :meth:`close`. ``run`` may be called repeatedly; the
    environment and the compiled agent are reused.
    """

    def __init__(self, cfg: Config, num_envs: int | None = None, models=None,
                 on_failed_try: Callable[[Episode, str], None] | None = None,
                 on_unstarted: Callable[[Episode], None] | None = None):
        from objnav_jax.agent.selectors import selector_info

        if cfg.map.num_channels == "auto":  # run_evaluation resolved it; a worker or a test may not have
            cfg = replace(cfg, map=replace(cfg.map, num_channels=dataset_num_channels(cfg)))
        self.cfg = cfg
        self.num_envs = int(num_envs or cfg.sim.num_envs)
        self.info = selector_info(cfg.agent.selector)
        enable_compile_cache(cfg.eval.compile_cache)  # before the first kernel compiles
        check_rollout(cfg)
        self._models = models
        self._own_models = False
        self._env = None
        self._agent = None
        self._jit = None  # the JitRunner of agent.rollout=jit
        self.env_steps = 0  # slot-steps of episodes (actions taken), over all runs
        self.picture_hook = None  # callable(record, agent, slot, running) for the first episodes
        # who retries: None -> this evaluator (eval.max_episode_tries); else each failed try is
        # handed to it (episode, "Type: message") and not retried here (the Ray driver's ledger)
        self.on_failed_try = on_failed_try
        # episodes queued here to run again (a fresh env) that no slot took before a stop: handed
        # to it when a run ends (the Ray worker gives them back to the driver)
        self.on_unstarted = on_unstarted

    # ------------------------------------------------------------------ parts

    @property
    def models(self):
        from objnav_jax.agent.detection import needs_model_server

        if self._models is None and needs_model_server(self.cfg):
            from objnav_jax.models import build_models

            self._models = build_models(self.cfg)
            self._own_models = True
        return self._models

    @property
    def agent(self):
        """The BatchAgent of this evaluator (built on first use)."""
        return self._ensure()[1]

    @property
    def env(self):
        """The BatchedEnv of this evaluator (built on first use; rebuilt after an error)."""
        return self._ensure()[0]

    def _ensure(self):
        if self._env is None:
            self._env = make_env(self.cfg, self.num_envs)
        if self._agent is None:
            from objnav_jax.agent.loop import BatchAgent

            grid = None
            if self.info.needs.ground_truth:
                grid = getattr(self._env, "truth_grid", None)
                if grid is None:
                    raise UserError(f"agent.selector={self.info.name} needs the simulator's ground truth "
                                    f"(sim.backend=procedural), not sim.backend={self.cfg.sim.backend!r}")
            self._agent = BatchAgent(self.cfg, self.num_envs, self.models, truth_grid=grid)
        return self._env, self._agent

    def _drop_env(self) -> None:
        if self._env is not None:
            try:
                self._env.close()
            except Exception:  # noqa: BLE001 - the env is already broken
                pass
        self._env = None

    def model_stats(self) -> dict | None:
        return self._models.stats() if self._models is not None else None

    def close(self) -> None:
        self._drop_env()
        if self._jit is not None:
            self._jit.close()
            self._jit = None
        if self._own_models and self._models is not None:
            self._models.close()
            self._models = None

    # ------------------------------------------------------------------ records

    def _record(self, run: _Running, log: dict, error: str | None = None) -> dict:
        return episode_record(self.cfg, run.episode, run.metrics, log=log, tries=run.tries,
                              wall_s=time.perf_counter() - run.t0, trajectory=run.trajectory,
                              collisions=run.collisions, error=error)

    # ------------------------------------------------------------------ the loop

    def run(self, episodes: Iterable[Episode], may_start: Callable[[], bool] = always) -> Iterator[dict]:
        """Yield one record per episode, in the order they finish. ``episodes`` (an iterable, or
        a source with ``take(n)``, see :class:`~objnav_jax.eval.feed.EpisodeFeed`) is read lazily, one episode whenever a slot
        is free; ``may_start()`` is asked right before each episode is taken (False after a
        SIGTERM: the running episodes finish, nothing new starts)."""
        queue = EpisodeFeed(episodes, may_start)
        if self.cfg.agent.rollout == "jit":
            yield from self._run_jit(queue)
            self._give_back(queue)
            return
        running: list[_Running | None] = [None] * self.num_envs
        collided = np.zeros(self.num_envs, bool)
        obs = None
        while True:
            env, agent = self._ensure()
            try:
                free = [i for i, r in enumerate(running) if r is None]
                taken = queue.take(len(free)) if free else []
                if taken:
                    yield from self._fill(env, agent, running, queue, free, taken)
                    obs = env.observe()
                    collided[free] = False
                if not any(r is not None for r in running):
                    if taken:
                        continue  # all of them were bad episodes: take more
                    self._give_back(queue)
                    return
                actions = agent.act(obs, collided)
                step = env.step(actions)
                obs, collided = step.observation, np.asarray(step.collided, bool).copy()
                positions = env.agent_positions()
                d_goal, d_obj = env.distances_to_goal(), env.distances_to_objects()
            except UserError:
                raise
            except Exception as err:  # noqa: BLE001 - one broken episode must not end the run
                yield from self._fail(running, queue, err)
                obs = None
                continue
            yield from self._advance(agent, running, actions, positions, d_goal, d_obj, collided, obs)

    def _run_jit(self, queue: EpisodeFeed) -> Iterator[dict]:
        from objnav_jax.eval.jit_runner import JitRunner

        if self._jit is None:
            self._jit = JitRunner(self.cfg, self.num_envs)
        for outcome in self._jit.run(queue):
            if outcome.record is not None:
                self.env_steps += outcome.record["num_steps"]
                yield outcome.record
            elif isinstance(outcome.error, UserError):  # a bad episode: recorded at once
                yield self._error_record(outcome.item, outcome.error)
            else:
                yield from self._failed_try(queue, outcome.item, outcome.error)

    def _give_back(self, queue: EpisodeFeed) -> None:
        """Hand the episodes queued to run again that no slot took (after a stop) to on_unstarted."""
        if self.on_unstarted is not None:
            for ep in queue.leftover():
                self.on_unstarted(ep)

    def _fill(self, env, agent, running, queue, free, taken) -> Iterator[dict]:
        """Reset free slots with the ``taken`` items; an episode whose reset raises a UserError
        (a bad episode) is recorded; any other exception fails a try of each episode not yet
        running (none is lost) and propagates (the caller fails the running ones)."""
        slots = free[: len(taken)]
        settled: list = []  # items recorded or started
        try:
            yield from self._reset(env, agent, running, slots, taken, settled)
        except UserError:
            raise
        except Exception as err:
            for item in taken:
                if not any(item is done for done in settled):
                    yield from self._failed_try(queue, item, err)
            raise

    def _reset(self, env, agent, running, slots, eps, settled: list) -> Iterator[dict]:
        try:
            env.reset_slots(slots, [e for e, _, _ in eps])
        except UserError as err:
            # a bad episode (missing scene, start outside): retry the others one by one
            if len(slots) == 1:
                settled.append(eps[0])
                yield self._error_record(eps[0], err)
                return
            for slot, item in zip(slots, eps):
                try:
                    env.reset_slots([slot], [item[0]])
                except UserError as err1:
                    settled.append(item)
                    yield self._error_record(item, err1)
                    continue
                self._start(env, agent, running, slot, item)
                settled.append(item)
            return
        for slot, item in zip(slots, eps):
            self._start(env, agent, running, slot, item)
            settled.append(item)

    def _start(self, env, agent, running, slot, item) -> None:
        ep, index, tries = item
        pos = env.agent_positions()[slot]
        metrics = EpisodeMetrics(self.cfg.sim.max_steps)
        metrics.reset(pos, float(env.distances_to_goal()[slot]), float(env.distances_to_objects()[slot]))
        run = _Running(ep, index, tries, metrics, time.perf_counter(), [pos.tolist()])
        run.start_pose = np.asarray(env.observe().pose[slot]).tolist()
        truths = [_oracle_inputs(env, slot, ep)] if self.info.needs.ground_truth else None
        agent.reset_slots([slot], [ep], truths)
        running[slot] = run

    def _failed_try(self, queue, item, err: BaseException, record=None) -> Iterator[dict]:
        """Try ``item`` (episode, index, tries) failed with ``err``: hand it to on_failed_try, queue
        its next try, or yield its error record (``record()``, else one at its start)."""
        ep, index, tries = item
        if self.on_failed_try is not None:
            self.on_failed_try(ep, error_text(err))
        elif tries < self.cfg.eval.max_episode_tries:
            queue.append((ep, index, tries + 1))
        else:
            yield record() if record is not None else self._error_record(item, err)

    def _error_record(self, item, err: BaseException) -> dict:
        ep, _, tries = item
        return error_record(self.cfg, ep, error_text(err), tries)

    def _fail(self, running, queue, err: BaseException) -> Iterator[dict]:
        named = getattr(err, "slots", None)
        hit = [i for i, r in enumerate(running) if r is not None and (named is None or i in named)]
        for i in hit:
            run = running[i]
            log = self._agent.release(i) if self._agent is not None else {}
            running[i] = None
            yield from self._failed_try(queue, (run.episode, run.index, run.tries), err, lambda: self._record(
                run, log, error_text(err)))
        # the environment may be inconsistent now: the other episodes restart on a fresh one
        for i, run in enumerate(running):
            if run is not None:
                self._agent.release(i)
                running[i] = None
                queue.appendleft((run.episode, run.index, run.tries))
        self._drop_env()

    def _advance(self, agent, running, actions, positions, d_goal, d_obj, collided, obs) -> Iterator[dict]:
        for i, run in enumerate(running):
            if run is None:
                continue
            run.metrics.update(positions[i], float(d_goal[i]), float(d_obj[i]), int(actions[i]))
            run.trajectory.append(positions[i].tolist())
            run.collisions += int(collided[i])
            self.env_steps += 1
            if self.picture_hook is not None:
                self.picture_hook.on_step(self, i, run, obs)
            if run.metrics.done:
                if self.picture_hook is not None:
                    self.picture_hook.on_end(self, i, run)
                record = self._record(run, agent.release(i))
                running[i] = None
                yield record


def _oracle_inputs(env, slot: int, ep: Episode):
    """The ground truth of the episode in ``slot`` for a selector that reads it (host arrays)."""
    from objnav_jax.agent.selectors.oracle import OracleInputs
    from objnav_jax.sim.types import yaw_from_quaternion

    start = np.array([ep.start_position[0], ep.start_position[2], yaw_from_quaternion(ep.start_rotation)], np.float32)
    return OracleInputs(env.ground_truth(slot).distance_field, start)


def run_evaluation(cfg: Config, out_dir: str | Path, resume: bool = False) -> dict:
    """Evaluate ``cfg`` into ``out_dir``; returns the summary. The folder is locked for the whole
    run and its identity checked on ``--resume`` (:func:`~objnav_jax.eval.identity.open_run`).
    Ctrl-C leaves a valid episodes.jsonl (and a summary of the finished episodes) and re-raises;
    SIGTERM finishes the running episodes within ``eval.term_grace_s``, writes the summary and
    raises :class:`~objnav_jax.eval.termination.Terminated`."""
    from objnav_jax.eval.identity import open_run
    from objnav_jax.eval.pictures import PictureHook
    from objnav_jax.eval.preflight import prepare
    from objnav_jax.eval.termination import disarm, raise_if_stopped, sigterm_grace, stop_requested

    cfg, episodes, dataset_notes = prepare(cfg)  # before the run folder is touched; map.num_channels resolved
    out_dir = Path(out_dir)
    with sigterm_grace(cfg.eval.term_grace_s), open_run(cfg, out_dir, resume) as (writer, identity):
        dump_config(cfg, out_dir / "config.yaml")
        todo = [ep for ep in episodes if episode_key(ep) not in writer.done]
        evaluator = BatchEvaluator(cfg)
        evaluator.picture_hook = PictureHook(cfg, out_dir)
        progress = RunProgress(cfg, total=len(todo))
        t0 = time.perf_counter()
        try:
            for record in evaluator.run(todo, may_start=lambda: not stop_requested()):
                progress.update(int(writer.write(record)), writer.records, evaluator.env_steps)
        finally:
            disarm()  # a SIGTERM deadline must not cut the summary short
            progress.close()
            summary = finish_run(out_dir, writer.records, cfg, wall_s=time.perf_counter() - t0,
                                 env_steps=evaluator.env_steps, model_stats=evaluator.model_stats(),
                                 identity=identity, terminated=stop_requested(), **dataset_notes)
            evaluator.close()
        raise_if_stopped(f"the running episodes finished; {len(writer.records)} episodes are written")
    return summary
