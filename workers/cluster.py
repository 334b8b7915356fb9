"""Local Ray clusters bound to 127.0.0.1: ``ray_session`` for the driver, ``LocalHead`` for a real head.

``ray_session(cfg)`` joins ``cfg.ray.address`` (or the job's cluster) or starts a throwaway
in-process cluster (``ray.init``) for the length of a ``with`` block. ``LocalHead`` runs ``ray start --head --block``
in a session of its own with every port chosen free at start, token authentication (the
token lives under a private ``HOME``) and its own ``--temp-dir``; ``stop()`` ends exactly
that cluster's processes and never calls ``ray stop`` (which stops every cluster of the user).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Self

__all__ = ["LocalHead", "LocalNode", "free_ports", "gpus_needed", "ray_session"]

LOOPBACK = "127.0.0.1"


def free_ports(n: int) -> list[int]:
    """``n`` distinct TCP ports on 127.0.0.1 that are free right now.

    The n sockets stay bound until all n ports are chosen: ports chosen one at a time, each
    socket closed before the next bind, can repeat (the kernel hands a just-freed port out
    again), and Ray refuses to start when two of its components share a port."""
    with contextlib.ExitStack() as stack:
        sockets = [stack.enter_context(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) for _ in range(n)]
        for s in sockets:
            s.bind((LOOPBACK, 0))
        return [s.getsockname()[1] for s in sockets]


def _loopback_env(metric_ports: tuple[int, int] | None = None) -> dict[str, str]:
    """Environment that keeps a local cluster on 127.0.0.1, off the fixed metrics ports (two
    free ports, or ``metric_ports`` chosen with the cluster's others)."""
    autoscaler, dashboard = metric_ports or free_ports(2)
    return {
        "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
        "AUTOSCALER_METRIC_PORT": str(autoscaler),
        "DASHBOARD_METRIC_PORT": str(dashboard),
    }


def _is_loopback(address: str) -> bool:
    """Whether a Ray address (``host:port``, ``ray://host:port``) names this machine's loopback."""
    host = address.split("://", 1)[-1].rsplit(":", 1)[0].strip("[]")
    return host in (LOOPBACK, "localhost", "::1")


@contextlib.contextmanager
def ray_session(cfg) -> Iterator[bool]:
    """Connect this process to Ray for the ``with`` block; yields True when it started a
    throwaway local cluster (ended on exit), False when it joined one.

    Inside a Ray job (``ray job submit``, which sets ``RAY_ADDRESS``) or with ``ray.address``
    set it joins that cluster; otherwise it starts one on 127.0.0.1 with enough CPUs for the
    workers and the model actors (at least this machine's count), the GPUs they reserve
    (:func:`gpus_needed`) and no dashboard.
    """
    import ray
    from ray._private import ray_constants

    quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
    if ray.is_initialized():
        yield False
        return
    address = cfg.ray.address or os.environ.get("RAY_ADDRESS")
    if address:
        saved_flag = ray_constants.ENABLE_RAY_CLUSTER
        if _is_loopback(address):  # else Ray 2.6x rewrites 127.0.0.1 to this machine's interface address
            ray_constants.ENABLE_RAY_CLUSTER = False
        try:
            ray.init(address=cfg.ray.address or None, **quiet)
            yield False
        finally:
            ray.shutdown()
            ray_constants.ENABLE_RAY_CLUSTER = saved_flag
        return
    saved_env = {k: os.environ.get(k) for k in _loopback_env()}
    saved_flag = ray_constants.ENABLE_RAY_CLUSTER
    os.environ.update(_loopback_env())
    ray_constants.ENABLE_RAY_CLUSTER = False  # read by this process when it picks its node address
    needed = cfg.ray.num_workers * cfg.ray.cpus_per_worker + cfg.vlm.replicas * cfg.ray.model_actor_cpus
    try:
        ray.init(
            num_cpus=max(os.cpu_count() or 1, math.ceil(needed)),
            num_gpus=gpus_needed(cfg),
            include_dashboard=False,
            _node_ip_address=LOOPBACK,
            **quiet,
        )
        yield True
    finally:
        ray.shutdown()
        ray_constants.ENABLE_RAY_CLUSTER = saved_flag
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def gpus_needed(cfg) -> int:
    """GPUs a run of ``cfg`` reserves, rounded up: ``vlm.replicas`` x ``vlm.num_gpus`` (0 when
    the selector needs no model) + ``ray.num_workers`` x ``ray.gpus_per_worker``. A throwaway
    cluster declares this many (on a machine without GPUs they are logical: Ray assigns ids and
    sets ``CUDA_VISIBLE_DEVICES``, nothing renders there)."""
    from objnav_jax.agent.selectors import selector_info

    models = cfg.vlm.replicas * cfg.vlm.num_gpus if selector_info(cfg.agent.selector).needs.models else 0.0
    return math.ceil(models + cfg.ray.num_workers * cfg.ray.gpus_per_worker - 1e-9)


def _tree(root: int) -> list[int]:
    """Process ids below ``root`` in the process tree or in its process group (from /proc)."""
    children: dict[int, list[int]] = {}
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid, ppid, pgrp = int(entry.name), int(fields[1]), int(fields[2])
        children.setdefault(ppid, []).append(pid)
        if pgrp == root and pid != root:
            found.append(pid)
    todo = [root]
    while todo:
        kids = children.get(todo.pop(), [])
        found += kids
        todo += kids
    return sorted(set(found))


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@dataclass
class LocalHead:
    """A real Ray head (``ray start --head --block``) on 127.0.0.1, private to its owner.

    ``env`` is the environment a client of this cluster needs (``HOME`` holding the token,
    ``RAY_ADDRESS``, the venv's ``bin`` first on ``PATH`` so that a job's ``python`` is this
    interpreter). Use as a context manager or call :meth:`stop`.
    """

    base_dir: Path
    num_cpus: int = 2
    extra_env: dict = field(default_factory=dict)  # e.g. JAX_COMPILATION_CACHE_DIR for its workers
    address: str = ""  # GCS host:port
    dashboard_url: str = ""  # job submission / dashboard, http://127.0.0.1:port
    env: dict = field(default_factory=dict)
    process: subprocess.Popen | None = None

    def start(self, timeout_s: float = 120.0) -> Self:
        self.base_dir = Path(self.base_dir)
        home, temp_dir = self.base_dir / "home", self.base_dir / "t"
        home.mkdir(parents=True, exist_ok=True)
        bin_dir = str(Path(sys.executable).parent)
        flags = ("--port", "--dashboard-port", "--ray-client-server-port", "--dashboard-agent-listen-port",
                 "--dashboard-agent-grpc-port", "--runtime-env-agent-port", "--metrics-export-port",
                 "--node-manager-port", "--object-manager-port")
        *picked, autoscaler_metric, dashboard_metric = free_ports(len(flags) + 2)  # all distinct
        ports = dict(zip(flags, picked))
        port, dash = ports["--port"], ports["--dashboard-port"]
        self.address, self.dashboard_url = f"{LOOPBACK}:{port}", f"http://{LOOPBACK}:{dash}"
        self.env = {
            **os.environ,
            **_loopback_env((autoscaler_metric, dashboard_metric)),
            "HOME": str(home),
            "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
            "RAY_ADDRESS": self.address,
            "RAY_API_SERVER_ADDRESS": self.dashboard_url,
            **self.extra_env,
        }
        self.env.pop("RAY_AUTH_TOKEN", None)
        self.env.pop("RAY_AUTH_TOKEN_PATH", None)
        ray_cli = [str(Path(bin_dir) / "ray")]
        subprocess.run(
            [*ray_cli, "get-auth-token", "--generate"],
            env=self.env,
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            timeout=60,
        )
        cmd = [
            *ray_cli,
            "start",
            "--head",
            "--block",
            "--node-ip-address",
            LOOPBACK,
            "--dashboard-host",
            LOOPBACK,
            "--include-dashboard",
            "true",
            "--num-cpus",
            str(self.num_cpus),
            "--temp-dir",
            str(temp_dir),
            "--disable-usage-stats",
            *(str(x) for kv in ports.items() for x in kv),
        ]
        with (self.base_dir / "head.log").open("wb") as log:
            self.process = subprocess.Popen(
                cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
            )
        try:
            self._wait_ready(timeout_s)
        except BaseException:
            self.stop()
            raise
        return self

    def _wait_ready(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(
                    f"ray start exited with {self.process.returncode}; see {self.base_dir}/head.log"
                )
            try:
                urllib.request.urlopen(f"{self.dashboard_url}/api/version", timeout=2)
                return
            except urllib.error.HTTPError:
                return  # it answers (401 without a token): the job server is up
            except (OSError, urllib.error.URLError):
                time.sleep(0.5)
        raise TimeoutError(f"Ray head not ready after {timeout_s:.0f} s; see {self.base_dir}/head.log")

    def pids(self) -> list[int]:
        """The live processes of this cluster: ``ray start`` and everything below it."""
        if self.process is None:
            return []
        return [p for p in [self.process.pid, *_tree(self.process.pid)] if _alive(p)]

    def stop(self, grace_s: float = 20.0) -> None:
        """SIGTERM ``ray start --block`` (it ends its node's processes), then SIGKILL what is left
        of this cluster's process tree and session. Other clusters are untouched."""
        if self.process is None:
            return
        tree = self.pids()
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(grace_s)
            except subprocess.TimeoutExpired:
                pass
        for pid in sorted(set(tree + _tree(self.process.pid)) - {self.process.pid}):
            if _alive(pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        self.process.kill()
        self.process.wait()
        self.process = None
        deadline = time.monotonic() + grace_s
        while any(_alive(p) for p in tree) and time.monotonic() < deadline:
            time.sleep(0.1)

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


@dataclass
class LocalNode:
    """A second Ray node (``ray start --address <head> --block``) on 127.0.0.1 joining ``head``.

    Ray refuses a non-head node unless ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=1``, and then turns
    a loopback head address into this machine's interface address. Run it (and the head) in a
    network namespace of its own with only ``lo`` (``unshare -rn``; the tests do): there that
    lookup fails and every address stays 127.0.0.1. :meth:`kill` is the node's sudden death.
    """

    base_dir: Path
    head: LocalHead
    num_cpus: int = 1
    process: subprocess.Popen | None = None

    def start(self) -> Self:
        self.base_dir = Path(self.base_dir)
        self.base_dir.mkdir(parents=True, exist_ok=True)
        env = {**self.head.env, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1"}
        flags = ("--node-manager-port", "--object-manager-port", "--dashboard-agent-listen-port",
                 "--dashboard-agent-grpc-port", "--runtime-env-agent-port", "--metrics-export-port")
        ports = dict(zip(flags, free_ports(len(flags))))  # all distinct
        cmd = [
            str(Path(sys.executable).parent / "ray"),
            "start",
            "--address",
            self.head.address,
            "--block",
            "--node-ip-address",
            LOOPBACK,
            "--num-cpus",
            str(self.num_cpus),
            "--disable-usage-stats",
            *(str(x) for kv in ports.items() for x in kv),
        ]
        with (self.base_dir / "node.log").open("wb") as log:
            self.process = subprocess.Popen(
                cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
            )
        return self

    def pids(self) -> list[int]:
        if self.process is None:
            return []
        return [p for p in [self.process.pid, *_tree(self.process.pid)] if _alive(p)]

    def kill(self) -> list[int]:
        """SIGKILL every process of this node at once (no clean-up runs); returns their pids."""
        pids = self.pids()
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if self.process is not None:
            self.process.wait()
        return pids
