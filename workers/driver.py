"""``objnav-jax eval --ray``: hand episodes to environment workers and write each result once.

The driver keeps every worker's inbox topped up with a small chunk beyond its environments
(a dead worker loses at most ``envs_per_worker + chunk`` unfinished episodes), writes each
record through :class:`~objnav_jax.eval.results.ResultsWriter` as it arrives (appended, flushed,
duplicates refused) and counts tries per :func:`~objnav_jax.eval.results.episode_key`. A worker
that dies (killed, out of memory) is restarted by Ray; an exception inside a worker's
evaluator fails its unfinished episodes in place. Either way those episodes run again; an
episode whose last allowed try (``eval.max_episode_tries``) is due runs alone on an empty
worker, so that a crash is blamed on it and not on its neighbours, and after its last failed
try it is recorded with ``failure_reason: "error: ..."``. A killed driver loses nothing that
was written; ``--resume`` runs the rest.
"""

from __future__ import annotations

import collections
import queue
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import ray
import ray._private.state as ray_state
from objnav_jax_workers.cluster import ray_session
from objnav_jax_workers.env_worker import make_env_worker
from ray.exceptions import RayActorError, RayError

from objnav_jax.config import Config, dump_config
from objnav_jax.errors import UserError
from objnav_jax.eval.identity import open_run
from objnav_jax.eval.progress import RunProgress
from objnav_jax.eval.records import error_record
from objnav_jax.eval.results import ResultsWriter, episode_key
from objnav_jax.eval.termination import disarm, raise_if_stopped, sigterm_grace, stop_requested, wait_for_stop
from objnav_jax.sim import Episode

__all__ = ["EpisodeLedger", "WorkersLostError", "run_distributed"]

EXCHANGE_WAIT_S = 0.5  # how long one exchange waits in a worker for a finished episode
MODEL_POLL_S = 1.0  # how often the progress line asks the model actors for their queues


class WorkersLostError(UserError, RuntimeError):
    """Every worker died for good before the dataset was done (the results so far are kept)."""


@dataclass
class EpisodeLedger:
    """Which episodes wait, which worker holds which, and how often each failed (no Ray)."""

    episodes: list[Episode]
    max_tries: int
    cfg: Config = field(default_factory=Config)  # what the error records are built with
    pending: collections.deque = field(init=False)
    solo_pending: collections.deque = field(init=False, default_factory=collections.deque)
    held: dict[int, dict[str, Episode]] = field(init=False, default_factory=dict)
    solo: set[int] = field(init=False, default_factory=set)  # workers running a last try alone
    tries: collections.Counter = field(init=False, default_factory=collections.Counter)

    def __post_init__(self) -> None:
        self.pending = collections.deque(self.episodes)

    def take(self, worker: int, room: int) -> list[Episode]:
        """Up to ``room`` episodes for ``worker``; a last try goes alone to an empty worker."""
        held = self.held.setdefault(worker, {})
        if worker in self.solo:
            return []
        if not held and self.solo_pending:
            self.solo.add(worker)
            chosen = [self.solo_pending.popleft()]
        else:
            chosen = [self.pending.popleft() for _ in range(min(room, len(self.pending)))]
        held.update((episode_key(ep), ep) for ep in chosen)
        return chosen

    def give_back(self, worker: int, episodes: list[Episode]) -> None:
        """``worker`` did not start ``episodes`` (a stop): they wait again, first in line, and
        no try is counted."""
        held = self.held.get(worker, {})
        for ep in reversed(episodes):
            if held.pop(episode_key(ep), None) is not None:
                self.pending.appendleft(ep)
        if not held:
            self.solo.discard(worker)

    def finish(self, worker: int, record: dict) -> None:
        self.held.get(worker, {}).pop(episode_key(record), None)
        if not self.held.get(worker):
            self.solo.discard(worker)

    def fail(self, worker: int, message: str) -> list[dict]:
        """Every episode ``worker`` holds failed once; returns the error records of those out
        of tries, queues the rest again (first in line)."""
        failed = list(self.held.pop(worker, {}).values())
        self.solo.discard(worker)
        out = [r for ep in reversed(failed) if (r := self._failed_try(ep, message)) is not None]
        return out[::-1]

    def fail_episode(self, worker: int, episode: Episode, message: str) -> dict | None:
        """One episode of ``worker`` failed a try (its evaluator caught the exception): its error
        record when out of tries, else None (queued again, first in line)."""
        self.held.get(worker, {}).pop(episode_key(episode), None)
        if not self.held.get(worker):
            self.solo.discard(worker)
        return self._failed_try(episode, message)

    def attempt(self, record: dict) -> int:
        """The try a finished record came from (1 + the failed tries before it)."""
        return self.tries[episode_key(record)] + 1

    def _failed_try(self, ep: Episode, message: str) -> dict | None:
        key = episode_key(ep)
        self.tries[key] += 1
        if self.tries[key] >= self.max_tries:
            return error_record(self.cfg, ep, message, self.tries[key])
        if self.tries[key] == self.max_tries - 1:
            self.solo_pending.appendleft(ep)
        else:
            self.pending.appendleft(ep)
        return None

    def holding(self, worker: int) -> int:
        return len(self.held.get(worker, {}))

    def waiting(self) -> int:
        return len(self.pending) + len(self.solo_pending)

    def done(self) -> bool:
        return not self.waiting() and not any(self.held.values())


@dataclass
class WorkerStats:
    """Per-worker counters for summary.json."""

    episodes: int = 0
    env_steps: int = 0
    failures: int = 0  # failed tries and unfinished episode sets lost to a death or an exception
    restarts: int = 0
    probe_failures: int = 0  # failed calls in a row while waiting for a restart
    pids: list[int] = field(default_factory=list)
    node_ip: str = ""
    gpu_ids: list[str] = field(default_factory=list)  # Ray's assignment (node ids)
    cuda_visible_devices: str | None = None  # as Ray set it in the worker
    jax_device: str | None = None  # the GPU JAX uses there (None: JAX on the CPU)
    render_device: int | None = None  # the sim.gpu_device_id its environments use
    model_retries: int = 0  # model calls sent again after a replica died under them
    errors: list[str] = field(default_factory=list)


class _Driver:
    """One run: workers, their in-flight exchanges and the results file."""

    def __init__(self, cfg: Config, writer: ResultsWriter, todo: list[Episode], model_actors: list,
                 model_names: list[str] | None):
        self.cfg = cfg
        self.writer = writer
        self.ledger = EpisodeLedger(todo, cfg.eval.max_episode_tries, cfg)
        self.model_actors = model_actors  # the replicas (empty: the selector needs no model)
        self.room = cfg.ray.envs_per_worker + max(1, (cfg.ray.envs_per_worker + 1) // 2)
        self.workers = {i: make_env_worker(cfg, i, model_names) for i in range(cfg.ray.num_workers)}
        self.stats = {i: WorkerStats() for i in self.workers}
        self.exchanges: dict = {}  # ObjectRef -> worker index
        self.sent: dict = {}  # ObjectRef of an exchange -> the episodes it handed over
        self.probes: dict = {}  # ObjectRef -> worker index (waiting for a restarted worker)
        self.dead: set[int] = set()  # out of restarts
        self.stops: dict = {}  # ObjectRef -> worker index (EnvWorker.stop after SIGTERM)
        self._stop_replies: queue.SimpleQueue = queue.SimpleQueue()  # [(ref, i)] from _stop_workers
        self._stop_lock = threading.Lock()
        self._stopping = False
        self._closing = threading.Event()
        self.model_queue: int | None = None
        self._model_refs: list = []
        self._model_polled = 0.0  # time.monotonic() of the last queue poll
        self.busy_s = 0.0  # time the run loop spent outside ray.wait (handling replies, sending)
        self.progress = RunProgress(cfg, total=len(todo))

    def _stop_workers(self) -> None:
        """After SIGTERM, once: tell every worker to start nothing more (their inboxes come back)."""
        with self._stop_lock:
            if self._stopping:
                return
            self._stopping = True
        self._stop_replies.put([(w.stop.remote(), i) for i, w in list(self.workers.items())])

    def _watch_for_stop(self) -> None:
        """A thread: the instant a SIGTERM arrives (the wakeup socket, not the late Python
        handler), stop the workers; the main thread may sit in ray.wait until then."""
        while not self._closing.is_set():
            if wait_for_stop(0.25):
                self._stop_workers()
                return

    def run(self) -> None:
        for i in self.workers:
            self.probes[self.workers[i].info.remote()] = i
        threading.Thread(target=self._watch_for_stop, name="objnav-stop-watch", daemon=True).start()
        while not self._finished():
            if stop_requested():
                self._stop_workers()
            while not self._stop_replies.empty():
                self.stops.update(self._stop_replies.get())
            refs = [*self.exchanges, *self.probes, *self.stops]
            if not refs:
                last = next((s.errors[-1] for s in self.stats.values() if s.errors), "no error reported")
                raise WorkersLostError(
                    f"all {len(self.stats)} Ray workers died with {self.ledger.waiting()} episodes left "
                    f"(last: {last}); the results so far are kept: run again with --resume"
                )
            ready, _ = ray.wait(refs, num_returns=1, timeout=1.0)
            t_busy = time.perf_counter()
            for ref in ready:
                if ref in self.exchanges:
                    self._on_exchange(ref, self.exchanges.pop(ref))
                elif ref in self.stops:
                    self._on_stop(ref, self.stops.pop(ref))
                else:
                    self._on_probe(ref, self.probes.pop(ref))
            self._poll_model_queue()
            self._show(0)
            self.busy_s += time.perf_counter() - t_busy

    def _finished(self) -> bool:
        """Every episode done; after SIGTERM, every episode a worker started (the others came
        back from the workers' inboxes)."""
        if stop_requested():
            return self._stopping and not self.stops and self._stop_replies.empty() and \
                not any(self.ledger.held.values())
        return self.ledger.done()

    def _on_stop(self, ref, i: int) -> None:
        try:
            self.ledger.give_back(i, ray.get(ref))
        except RayError:  # dead: the exchange or probe in flight reports it
            pass

    def env_steps(self) -> int:
        return sum(s.env_steps for s in self.stats.values())

    def _show(self, written: int) -> None:
        alive = len(self.workers) - len(self.dead) - len(set(self.probes.values()))
        extra = {"workers": f"{alive}/{len(self.workers)}"}
        if self.model_queue is not None:
            extra["model_queue"] = self.model_queue
        self.progress.update(written, self.writer.records, self.env_steps(), **extra)

    def _idle(self) -> list[int]:
        busy = {*self.exchanges.values(), *self.probes.values(), *self.dead}
        return [i for i in self.workers if i not in busy]

    def _send(self, i: int) -> None:
        """Top up worker ``i`` and wait for its records (nothing to do: it stays idle)."""
        room = 0 if stop_requested() else self.room - self.ledger.holding(i)  # SIGTERM: nothing new
        episodes = self.ledger.take(i, room) if room > 0 else []
        if episodes or self.ledger.holding(i):
            ref = self.workers[i].exchange.remote(episodes, EXCHANGE_WAIT_S)
            self.exchanges[ref], self.sent[ref] = i, episodes

    def _on_exchange(self, ref, i: int) -> None:
        sent = self.sent.pop(ref)
        try:
            reply = ray.get(ref)
        except RayError as err:
            self._fail(i, f"{type(err).__name__}: worker {i} (pid {self._pid(i)}) died")
            self.probes[self.workers[i].info.remote()] = i
            return
        written = self._on_restart_between_exchanges(i, reply["pid"], sent)
        self.ledger.give_back(i, reply["returned"])
        for episode, message in reply["failed"]:  # tries the worker's evaluator saw fail: ours to retry
            self.stats[i].failures += 1
            self.stats[i].errors.append(message)
            record = self.ledger.fail_episode(i, episode, message)
            written += record is not None and self.writer.write(record)
        self.stats[i].env_steps += int(reply["env_steps"])  # every simulated step, failed tries included
        self.stats[i].model_retries += int(reply.get("model_retries", 0))
        for record in reply["records"]:
            record = {**record, "tries": self.ledger.attempt(record)}
            self.ledger.finish(i, record)
            if self.writer.write(record):
                written += 1
                self.stats[i].episodes += 1
        if reply["fatal"]:
            raise UserError(f"worker {i}: {reply['error']}")
        if reply["error"] is not None:
            self._fail(i, reply["error"])
        self._show(written)
        self._send(i)

    def _on_probe(self, ref, i: int) -> None:
        try:
            info = ray.get(ref)
        except RayError as err:
            self.stats[i].probe_failures += 1
            budget = self.cfg.ray.max_worker_restarts
            permanent = getattr(err, "actor_init_failed", False) or not isinstance(err, RayActorError)
            if permanent or self.stats[i].probe_failures > (budget if budget >= 0 else 100):
                self.dead.add(i)
                self.stats[i].errors.append(_first_line(err))
                self._fail(i, f"{type(err).__name__}: worker {i} is gone")
            else:  # it may be restarting: ask again
                self.probes[self.workers[i].info.remote()] = i
            return
        self.stats[i].probe_failures = 0
        self.stats[i].node_ip = info["node_ip"]
        self.stats[i].gpu_ids = list(info.get("gpu_ids", []))
        self.stats[i].render_device = info.get("render_device")
        self.stats[i].cuda_visible_devices = info.get("cuda_visible_devices")
        self.stats[i].jax_device = info.get("jax_device")
        self._new_pid(i, info["pid"])
        self._send(i)

    def _new_pid(self, i: int, pid: int) -> bool:
        """Note the process worker ``i`` answered from; True if it is a restarted one."""
        pids = self.stats[i].pids
        if pids and pids[-1] == pid:
            return False
        self.stats[i].restarts += bool(pids)
        pids.append(pid)
        return len(pids) > 1

    def _on_restart_between_exchanges(self, i: int, pid: int, sent: list[Episode]) -> int:
        """Ray restarted worker ``i`` after its last reply and before this exchange reached it
        (no call of ours was in flight to fail): what the dead process held, all but the
        episodes this exchange handed to the new one, failed a try. Returns the records written."""
        before = self._pid(i)
        if not self._new_pid(i, pid):
            return 0
        kept = {episode_key(ep) for ep in sent}
        lost = [ep for key, ep in self.ledger.held.get(i, {}).items() if key not in kept]
        if not lost:
            return 0
        message = f"RayActorError: worker {i} (pid {before}) died between exchanges"
        self.stats[i].failures += 1
        self.stats[i].errors.append(message)
        return sum(self.writer.write(r) for ep in lost if (r := self.ledger.fail_episode(i, ep, message)))

    def _pid(self, i: int) -> int | None:
        return self.stats[i].pids[-1] if self.stats[i].pids else None

    def _fail(self, i: int, message: str) -> None:
        """Worker ``i`` lost what it held; write the episodes out of tries, wake idle workers."""
        if self.ledger.holding(i):
            self.stats[i].failures += 1
            self.stats[i].errors.append(message)
        written = sum(self.writer.write(r) for r in self.ledger.fail(i, message))
        self._show(written)
        for j in self._idle():
            if j != i:
                self._send(j)

    def _poll_model_queue(self) -> None:
        """Ask the model actors for their queue lengths at most every ``MODEL_POLL_S`` (never
        blocks); the progress line shows the sum. (Was: ``stats()`` at every turn of the loop,
        whose percentiles over 10,000 waits per kind ran under the server's lock, holding up
        its batching thread more the longer the run.)"""
        if not self.model_actors:
            return
        if self._model_refs:
            ready, _ = ray.wait(self._model_refs, num_returns=len(self._model_refs), timeout=0)
            if len(ready) < len(self._model_refs):
                return
            try:
                self.model_queue = sum(int(ray.get(r)) for r in self._model_refs)
            except (RayError, TypeError, ValueError):
                self.model_queue = None
            self._model_refs = []
        if time.monotonic() - self._model_polled < MODEL_POLL_S:
            return
        self._model_polled = time.monotonic()
        self._model_refs = [a.queue.remote() for a in self.model_actors]

    def worker_summary(self, wall_s: float) -> list[dict]:
        return [
            {
                "worker": i,
                "episodes": s.episodes,
                "env_steps": s.env_steps,
                "episodes_per_hour": 3600.0 * s.episodes / wall_s if wall_s > 0 else None,
                "env_steps_per_s": s.env_steps / wall_s if wall_s > 0 else None,
                "restarts": s.restarts,
                "failures": s.failures,
                "pids": s.pids,
                "node_ip": s.node_ip,
                "gpu_ids": s.gpu_ids,
                "render_device": s.render_device,
                "model_retries": s.model_retries,
                "errors": s.errors[-10:],
            }
            for i, s in self.stats.items()
        ]

    def placement(self) -> list[dict]:
        """summary.json's ``workers``: each worker's GPUs (Ray's ids) and render device."""
        return [{"worker": i, "gpu_ids": s.gpu_ids, "cuda_visible_devices": s.cuda_visible_devices,
                 "render_device": s.render_device, "jax_device": s.jax_device, "node_ip": s.node_ip}
                for i, s in self.stats.items()]

    def _sync_restarts(self) -> None:
        """Restarts and the last pid of each worker as Ray's GCS knows them: a worker restarted
        near the end of a run is counted even if no probe of the driver met it."""
        for i, handle in self.workers.items():
            try:
                info = ray_state.actors(handle._actor_id.hex())
            except Exception:  # noqa: BLE001 - the GCS may be gone; keep the probes' count
                continue
            stats = self.stats[i]
            stats.restarts = max(stats.restarts, int(info.get("NumRestarts", 0)))
            pid = int(info.get("Pid") or 0)
            if pid and pid not in stats.pids:
                stats.pids.append(pid)

    def close(self) -> None:
        self._closing.set()
        self._sync_restarts()
        self.progress.close()
        for handle in [*self.workers.values(), *self.model_actors]:
            ray.kill(handle, no_restart=True)


def _model_actors(cfg: Config) -> tuple[list, list[str] | None]:
    """The ``vlm.replicas`` model actors and their (unique) names, by which workers find them;
    ([], None) for a run that needs no model (``needs_model_server``: a model selector or
    detection.mode=model)."""
    from objnav_jax_workers.model_actor import create_model_actors, replica_names

    from objnav_jax.agent.detection import needs_model_server

    if not needs_model_server(cfg):
        return [], None
    name = f"objnav-model-{uuid.uuid4().hex[:12]}"
    return create_model_actors(cfg, name), replica_names(name, cfg.vlm.replicas)


def _warn_if_too_small(cfg: Config) -> None:
    """Actors that the cluster can't place wait forever: say so on stderr (an autoscaler may
    still add nodes)."""
    have = ray.cluster_resources()
    from objnav_jax.agent.detection import needs_model_server

    models = cfg.vlm.replicas if needs_model_server(cfg) else 0
    cpus = cfg.ray.num_workers * cfg.ray.cpus_per_worker + models * cfg.ray.model_actor_cpus
    gpus = cfg.ray.num_workers * cfg.ray.gpus_per_worker + models * cfg.vlm.num_gpus
    if have.get("CPU", 0.0) < cpus or have.get("GPU", 0.0) < gpus - 1e-9:
        print(
            f"objnav-jax: warning: the run needs {cpus:g} CPUs and {gpus:g} GPUs, the cluster "
            f"has {have.get('CPU', 0.0):g} and {have.get('GPU', 0.0):g}: some actors wait for resources",
            file=sys.stderr,
        )


def _check_started(model_actors: list) -> None:
    """Wait for the model actors' constructors; a failure there (a missing model) is one line."""
    try:
        ray.get([a.stats.remote() for a in model_actors])
    except RayError as err:
        raise UserError(f"the model actor did not start: {_first_line(err)}") from None


def _first_line(err: BaseException) -> str:
    """The innermost cause's ``Type: message`` of a Ray error, on one line."""
    cause = getattr(err, "cause", None) or err
    lines = [ln for ln in str(cause).splitlines() if ln.strip()]
    return f"{type(cause).__name__}: {lines[-1].strip() if lines else ''}"[:300]


def _model_stats(model_actors: list) -> dict | None:
    """The replicas' server counters added up (None without models or when one is gone)."""
    from objnav_jax_workers.model_router import merge_model_stats

    if not model_actors:
        return None
    try:
        return merge_model_stats(ray.get([a.stats.remote() for a in model_actors], timeout=30))
    except RayError:
        return None


def _replica_summary(model_actors: list, names: list[str] | None, workers: list[dict]) -> dict | None:
    """summary.json's ``model_server``: per replica its name, GPUs (Ray's ids), pid, restarts
    (Ray's count) and the requests and calls it served since its last start; ``retries``: calls
    the workers' routers sent again after a replica died under them."""
    if not model_actors:
        return None
    replicas = []
    asked = [[h.info.remote(), h.stats.remote()] for h in model_actors]  # all at once: one 30 s bound
    deadline = time.monotonic() + 30.0
    for handle, name, refs in zip(model_actors, names or [], asked):
        row: dict = {"name": name, "gpu_ids": None, "pid": None, "calls": None, "requests": None, "restarts": None}
        try:
            info, stats = ray.get(refs, timeout=max(0.1, deadline - time.monotonic()))
            row |= {"gpu_ids": info["gpu_ids"], "pid": info["pid"], "calls": info["calls"],
                    "requests": sum(v["requests"] for v in stats.values() if isinstance(v, dict))}
        except RayError:
            pass
        try:
            row["restarts"] = int(ray_state.actors(handle._actor_id.hex()).get("NumRestarts", 0))
        except Exception:  # noqa: BLE001 - the GCS may be gone
            pass
        replicas.append(row)
    return {"replicas": replicas, "routing": "least calls in flight, per worker process",
            "retries": sum(w["model_retries"] for w in workers)}


def run_distributed(cfg: Config, out_dir: Path, resume: bool = False) -> dict:
    """Evaluate the configured dataset on Ray workers; writes episodes.jsonl, config.yaml and
    summary.json/md into ``out_dir`` (the summary also when interrupted) and returns the summary.
    The folder is locked for the whole run; SIGTERM: no new episodes, those held finish within
    ``eval.term_grace_s``, then :class:`~objnav_jax.eval.termination.Terminated`."""
    from objnav_jax.eval.preflight import prepare

    out_dir = Path(out_dir)
    cfg, episodes, dataset_notes = prepare(cfg)  # before the run folder is touched; map.num_channels resolved
    with open_run(cfg, out_dir, resume) as (writer, identity):
        t0 = time.monotonic()
        with ray_session(cfg), sigterm_grace(cfg.eval.term_grace_s):  # after ray.init, which sets its own
            summary = _run(cfg, out_dir, writer, identity, episodes, t0, dataset_notes)
        raise_if_stopped(f"the running episodes finished; {len(writer.records)} episodes are written")
    if any(w["failures"] for w in summary["ray"]["workers"]):
        print(
            f"objnav-jax: some workers failed and were retried; see {out_dir}/summary.json", file=sys.stderr
        )
    return summary


def _run(cfg: Config, out_dir: Path, writer: ResultsWriter, identity: dict, episodes: list, t0: float,
         dataset_notes: dict) -> dict:
    """The run inside the locked folder and the Ray session; the summary is written also when
    interrupted (Ctrl-C, SIGTERM, a fatal error). ``dataset_notes``: preflight's summary
    additions (unmapped categories skipped)."""
    from objnav_jax.eval.summary import finish_run

    dump_config(cfg, out_dir / "config.yaml")
    todo = [ep for ep in episodes if episode_key(ep) not in writer.done]
    _warn_if_too_small(cfg)  # the config's paths are absolute (objnav_jax.config): workers find them anywhere
    model_actors, model_names = _model_actors(cfg)
    driver = _Driver(cfg, writer, todo, model_actors, model_names)  # workers start now
    model_stats = model_server = None
    try:
        _check_started(model_actors)
        driver.run()
        model_stats = _model_stats(model_actors)
    finally:  # also after Ctrl-C or a fatal error: a summary of what is done
        disarm()
        workers = driver.worker_summary(time.monotonic() - t0)
        try:
            model_server = _replica_summary(model_actors, model_names, workers)
        except Exception:  # noqa: BLE001 - a summary of what is known beats none
            model_server = None
        driver.close()
        wall_s = time.monotonic() - t0
        keys = {episode_key(ep) for ep in episodes}
        records = [r for r in writer.records if episode_key(r) in keys]
        ray_part = {
            "workers": driver.worker_summary(wall_s),
            "episodes_this_run": len(todo),
            "cluster_resources": ray.cluster_resources(),
            "driver_busy_s": driver.busy_s,  # the run loop's time outside ray.wait
            "driver_busy_fraction": driver.busy_s / wall_s if wall_s > 0 else None,
        }
        placement = {"workers": driver.placement()} | ({"model_server": model_server} if model_server else {})
        summary = finish_run(out_dir, records, cfg, wall_s=wall_s, env_steps=driver.env_steps(),
                             model_stats=model_stats, identity=identity, terminated=stop_requested(), ray=ray_part,
                             **placement, **dataset_notes)
    return summary
