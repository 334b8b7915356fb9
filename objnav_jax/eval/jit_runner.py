"""``agent.rollout: jit``: a run's episodes as whole-episode jitted rollouts (eval/rollout.py).

The episodes go in chunks of ``num_envs // agent.host_threads`` slots, one chunk per host thread
at a time (XLA:CPU runs one call on one core); each chunk is one :func:`~objnav_jax.eval.rollout.rollout`
call, and its records are built from the returned positions and actions by the same
:func:`~objnav_jax.eval.records.episode_record` as the host loop's, with the simulator's ground
truth (procedural backend). No pictures are drawn in this mode.

The runner owns no retries: it takes (episode, index, try) items from the evaluator's
:class:`~objnav_jax.eval.feed.EpisodeFeed` and reports each item's outcome (a record, or the
exception that failed its try); :class:`~objnav_jax.eval.runner.BatchEvaluator` retries, as it
does for the host loop. A chunk's wall time is shared among its episodes by their steps (the
slots of a chunk run one after another).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import NamedTuple

import jax
import numpy as np

from objnav_jax.config import Config
from objnav_jax.errors import UserError

__all__ = ["JitRunner", "Outcome", "check_jit", "check_rollout"]


def check_rollout(cfg: Config) -> None:
    """UserError (one line) for ``agent.rollout=jit`` with what it cannot run; host runs all."""
    if cfg.agent.rollout == "jit":
        check_jit(cfg)


def check_jit(cfg: Config) -> None:
    """UserError (one line) unless ``cfg`` can run as a jitted rollout."""
    from objnav_jax.agent.selectors import selector_info

    if cfg.sim.backend != "procedural":
        raise UserError(f"agent.rollout=jit needs sim.backend=procedural, not {cfg.sim.backend!r}")
    if not selector_info(cfg.agent.selector).jit:
        raise UserError(f"agent.rollout=jit runs the selectors that choose on the device without a model "
                        f"(random, nearest, oracle), not {cfg.agent.selector!r} (use agent.rollout=host)")
    if cfg.detection.mode != "gt":
        raise UserError(f"agent.rollout=jit needs detection.mode=gt, not {cfg.detection.mode!r}")


class Outcome(NamedTuple):
    """What became of one feed item (episode, index, try): its ``record``, or the ``error`` that
    failed the try (a UserError: a bad episode, recorded at once)."""

    item: tuple
    record: dict | None = None
    error: BaseException | None = None


class JitRunner:
    """Runs episodes as jitted rollouts on ``num_envs`` slots."""

    def __init__(self, cfg: Config, num_envs: int):
        from objnav_jax.agent.params import step_params
        from objnav_jax.agent.selectors import make_selector, selector_info
        from objnav_jax.eval.rollout import RolloutSpec
        from objnav_jax.sim.procedural import core
        from objnav_jax.sim.procedural.env import TRUTH_GRID, ProceduralEnv

        check_jit(cfg)
        info = selector_info(cfg.agent.selector)
        self.cfg = cfg
        self.threads = max(1, min(cfg.agent.host_threads, num_envs))
        self.chunk = max(1, num_envs // self.threads)
        params = step_params(cfg, info)
        self.oracle = info.needs.ground_truth
        self.spec = RolloutSpec(params, core.sim_params(cfg), make_selector(cfg, spec=params.spec, truth_grid=TRUTH_GRID),
                                cfg.sim.max_steps)
        self.env = ProceduralEnv(cfg, 1)  # its scene and ground-truth caches (episode_arrays)

    def warm_up(self, episode) -> None:
        """Compile the rollout (a chunk of ``episode`` with every slot inactive: no steps), so that
        a timed run does not compile."""
        from objnav_jax.eval.rollout import rollout

        inputs = self._inputs([((episode, 0, 1), *self.env.episode_arrays(episode))])
        rollout(self.spec, inputs._replace(active=np.zeros_like(inputs.active))).steps.block_until_ready()

    def _inputs(self, rows):
        """EpisodeInputs of ``rows`` (item, tables, blocked, start, truth), padded to a chunk."""
        from objnav_jax.agent.params import episode_salt, our_category, target_channel
        from objnav_jax.categories import category_id
        from objnav_jax.eval.rollout import EpisodeInputs

        pad = self.chunk - len(rows)
        rows = rows + [rows[0]] * pad
        eps = [r[0][0] for r in rows]
        return EpisodeInputs(
            tables=np.stack([r[1] for r in rows]),
            blocked=np.stack([r[2] for r in rows]),
            start=np.stack([r[3] for r in rows]),
            channel=np.array([target_channel(ep.object_category, self.spec.step.spec.num_channels) for ep in eps],
                             np.int32),
            goal=np.array([category_id(our_category(ep.object_category)) for ep in eps], np.int32),
            salt=np.array([episode_salt(ep) for ep in eps], np.uint32),
            active=np.arange(self.chunk) < self.chunk - pad,
            truth=(np.stack([r[4].distance_field for r in rows]) if self.oracle
                   else np.zeros((len(rows), 1, 1), np.float32)),
            seed=np.uint32(self.cfg.agent.seed),
        )

    def _run_chunk(self, rows):
        """(rows, rollout result as host arrays or the exception, wall seconds); on a thread."""
        from objnav_jax.eval.rollout import rollout

        t0 = time.perf_counter()
        try:
            out = rollout(self.spec, self._inputs(rows))
            out = jax.tree.map(np.asarray, out)
        except Exception as err:  # noqa: BLE001 - the chunk's tries fail, the run goes on
            out = err
        return rows, out, time.perf_counter() - t0

    def _outcomes(self, rows, out, wall_s: float) -> Iterator[Outcome]:
        if isinstance(out, BaseException):
            for row in rows:
                yield Outcome(row[0], error=out)
            return
        steps = np.maximum(out.steps[: len(rows)], 1).astype(np.float64)
        for k, row in enumerate(rows):
            yield Outcome(row[0], record=self._record(row[0], row[4], out, k, wall_s * steps[k] / steps.sum()))

    def _record(self, item, truth, out, k: int, wall_s: float) -> dict:
        from objnav_jax.agent.detection_quality import quality_block
        from objnav_jax.eval.metrics import EpisodeMetrics
        from objnav_jax.eval.records import episode_record
        from objnav_jax.sim.procedural import ground_truth as gt

        ep, _, tries = item
        n = int(out.steps[k])
        xz = out.xz[k, : n + 1]
        positions = np.stack([xz[:, 0], np.zeros(n + 1, np.float32), xz[:, 1]], axis=1)
        d_goal = gt.lookup_distance(truth.distance_field, xz[:, 0], xz[:, 1])
        objects = list(truth.goal_objects)
        metrics = EpisodeMetrics(self.cfg.sim.max_steps)
        metrics.reset(positions[0], float(d_goal[0]), gt.object_distance(objects, float(xz[0, 0]), float(xz[0, 1])))
        for t in range(n):
            d_obj = gt.object_distance(objects, float(xz[t + 1, 0]), float(xz[t + 1, 1])) if t == n - 1 else math.inf
            metrics.update(positions[t + 1], float(d_goal[t + 1]), d_obj, int(out.action[k, t]))
        detection = quality_block(*(a[k] for a in out.quality))
        return episode_record(self.cfg, ep, metrics, log={"gave_up": bool(out.gave_up[k]), "detection": detection},
                              tries=tries,
                              wall_s=wall_s, trajectory=positions.tolist(), collisions=int(out.collided[k, :n].sum()))

    def run(self, feed) -> Iterator[Outcome]:
        """Take items from ``feed`` (EpisodeFeed) a chunk at a time and yield each one's Outcome
        as its chunk ends; an episode whose scene or start cannot be prepared fails at once."""
        with ThreadPoolExecutor(self.threads, thread_name_prefix="objnav-rollout") as pool:
            running: set[Future] = set()
            while True:
                while len(running) < self.threads:
                    items = feed.take(self.chunk)
                    if not items:
                        break
                    rows = []
                    for item in items:
                        try:
                            rows.append((item, *self.env.episode_arrays(item[0])))
                        except Exception as err:  # noqa: BLE001 - one try of this episode fails
                            yield Outcome(item, error=err)
                    if rows:
                        running.add(pool.submit(self._run_chunk, rows))
                if not running:
                    return
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield from self._outcomes(*fut.result())

    def close(self) -> None:
        self.env.close()
