"""Ray as the engine of an experiment: one task per run, at most one run per CPU.

With no address Ray starts on this machine (loopback only: ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``
is set before Ray starts, so every listener is on 127.0.0.1), with its state in a temporary folder
of its own, never the shared /tmp/ray, never joining another program's Ray, and its workers at the
driver's priority unless ``nice`` says otherwise; with ``--address`` the driver joins an existing
cluster. Each task is a streaming generator (:func:`task.run_job`), so a checkpoint reaches the
driver's experiment folder after every stage and an interrupted experiment resumes from there,
wherever its runs were.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import socket
import tempfile
import time
from collections.abc import Callable

from devlearn.errors import UsageError
from devlearn.experiments.folder import ExperimentFolder
from devlearn.experiments.spec import RunJob
from devlearn.runs.checkpoint import MANIFEST

INSTALL_HINT = "Ray is not installed: pip install 'devlearn[experiments]' (or pip install 'ray[default]')"


def import_ray():
    """Ray, with loopback-only listeners for a local instance; a UsageError saying how to install it."""
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    try:
        import ray
    except ImportError:
        raise UsageError(INSTALL_HINT) from None
    return ray


def check_address(address: str) -> None:
    """Fail fast (one line) when nothing listens at a ``host:port`` address; Ray itself would retry
    for a minute. ``auto`` and ``ray://`` client addresses are left to Ray."""
    if address == "auto" or "://" in address:
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise UsageError(f"--address {address}: expected HOST:PORT of a Ray head (e.g. 10.0.0.5:6379), auto or ray://")
    try:
        socket.create_connection((host, int(port)), timeout=3).close()
    except OSError as e:
        raise UsageError(f"--address {address}: no Ray cluster answers there ({e.strerror or e})") from None


RAY_OPTIONS = dict(include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)


def init_local_ray(ray, cpus: int, nice: int) -> str:
    """A Ray of this program's own on this machine, with ``cpus`` CPUs; returns its temporary folder
    (remove it after ``ray.shutdown()``). RAY_ADDRESS would join another Ray; the raylet reads the
    workers' niceness from the environment (Ray's default is 15: a crawl beside ordinary work). A
    short folder: Ray's socket paths live in it (at most 107 bytes)."""
    os.environ.pop("RAY_ADDRESS", None)
    os.environ["RAY_worker_niceness"] = str(nice)
    temp_dir = tempfile.mkdtemp(prefix="devlearn-ray-", dir="/tmp" if os.name == "posix" else None)
    try:
        ray.init(address="local", num_cpus=cpus, _temp_dir=temp_dir, **RAY_OPTIONS)
    except (ConnectionError, RuntimeError, ValueError) as e:
        shutil.rmtree(temp_dir, ignore_errors=True)
        raise UsageError(f"local Ray: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from None
    return temp_dir


def join_cluster(ray, address: str) -> None:
    """Join the Ray cluster the user named with ``--address``; one line when it cannot be joined."""
    check_address(address)
    try:
        ray.init(address=address, **RAY_OPTIONS)
    except (ConnectionError, RuntimeError, ValueError) as e:
        raise UsageError(f"--address {address}: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from None


class Stopped(BaseException):
    """``stop()`` became true while the runs went on: they were cancelled, their checkpoints kept."""


class RayEngine:
    def __init__(self, address: str | None = None, workers: int | None = None, nice: int = 0,
                 task: Callable | None = None, robots: int = 1):
        """``robots``: the bodies of each run (``devlearn --robots N``); a run takes a CPU per body,
        and its own Ray plays them there."""
        if workers is not None and workers < 1:
            raise UsageError(f"--workers {workers}: need at least 1")
        if not 0 <= nice <= 19:
            raise UsageError(f"--nice {nice}: expected 0 (the driver's priority) to 19")
        self.ray = import_ray()
        self.temp_dir = None
        if address:
            join_cluster(self.ray, address)
        else:
            # A run of more bodies than this machine has CPUs still runs, as it does alone.
            self.temp_dir = init_local_ray(self.ray, max(workers or os.cpu_count() or 1, robots), nice)
        cpus = int(self.ray.cluster_resources().get("CPU", 1))
        if robots > cpus:
            self.shutdown()
            raise UsageError(f"robots = {robots}: a run takes a CPU per robot, and the Ray cluster at {address} has "
                             f"{cpus} CPUs")
        self.slots = workers or max(1, cpus // robots)
        from devlearn.experiments.task import run_job

        # One CPU per run; no automatic retry: a run whose node died is recorded as failed and
        # resumes from its last checkpoint when the experiment is run again. ``task`` (a generator
        # of the items run_job yields) is what each job runs: run_job, or replay_job.
        self._remote = self.ray.remote(num_cpus=1, max_retries=0)(task or run_job)

    def info(self) -> dict:
        nodes = [n for n in self.ray.nodes() if n.get("Alive")]
        return {"name": "ray", "version": self.ray.__version__, "nodes": len(nodes),
                "cpus": int(self.ray.cluster_resources().get("CPU", 0)), "slots": self.slots,
                "address": self.ray.get_runtime_context().gcs_address}

    def shutdown(self) -> None:
        try:
            self.ray.shutdown()
        finally:
            self._remove_temp_dir()

    def _remove_temp_dir(self) -> None:
        if self.temp_dir is not None:
            shutil.rmtree(self.temp_dir, ignore_errors=True)
            self.temp_dir = None

    def run(self, jobs: list[RunJob], folder: ExperimentFolder, on_result: Callable[[str, dict], None],
            stop: Callable[[], bool] = lambda: False, inputs: Callable[[RunJob], dict] | None = None) -> None:
        """Run ``jobs`` (at most ``slots`` at once), writing every snapshot into ``folder``; calls
        ``on_result(run_id, item)`` as each run is sent (kind "started"), after each stage (kind
        "checkpoint", with the stage index) and as
        each run ends (kind "finished" or "failed", with the error, wall time and node). On an interrupt the
        runs still going are cancelled (their last checkpoint stays in the folder) and it re-raises;
        when ``stop()`` turns true (checked every second) likewise, raising Stopped. A signal
        handler sets what ``stop`` reads rather than raising: an exception raised inside Ray's wait
        comes out as a SystemError."""
        queue = list(jobs)
        inflight: dict = {}  # generator -> job
        try:
            while queue or inflight:
                if stop():
                    raise Stopped()
                while queue and len(inflight) < self.slots:
                    job = queue.pop(0)
                    if inputs is not None:  # what the task needs besides the job (a replay: its run's files)
                        given = inputs(job)
                    else:
                        given = folder.partial(job.id)
                        if given is None:
                            folder.reset(job.id)  # a folder without a checkpoint has nothing to resume
                    remote = self._remote.options(num_cpus=job.robots) if job.robots > 1 else self._remote
                    inflight[remote.remote(job.as_dict(), given)] = job
                    on_result(job.id, {"kind": "started"})
                ready, _ = self.ray.wait(list(inflight), num_returns=1, timeout=1.0)
                for gen in ready:
                    job = inflight[gen]
                    try:
                        item = self.ray.get(next(gen))
                    except StopIteration:
                        del inflight[gen]
                        continue
                    except self.ray.exceptions.RayError as e:
                        del inflight[gen]
                        lines = str(e).strip().splitlines()
                        on_result(job.id, {"kind": "failed", "wall_s": None, "node": None,
                                           "error": f"{type(e).__name__}: {lines[-1] if lines else ''}".strip()})
                        continue
                    if item["files"]:
                        folder.store(job.id, item["files"], finished=item["kind"] == "finished")
                    if item["kind"] == "checkpoint" and MANIFEST in item["files"]:
                        item["stage"] = json.loads(item["files"][MANIFEST])["stage"]
                    on_result(job.id, item)
        except BaseException:
            self._cancel(list(inflight))
            raise

    def _cancel(self, gens: list, grace_s: float = 20.0) -> None:
        """Cancel the runs still going and give each task time to stop its run (SIGTERM, as Ctrl-C
        on a standalone run) and remove its scratch folder before Ray goes away."""
        for gen in gens:
            try:
                self.ray.cancel(gen)
            except Exception:  # noqa: BLE001 - best effort while stopping; shutdown follows
                pass
        deadline = time.monotonic() + grace_s
        for gen in gens:
            while time.monotonic() < deadline:
                try:
                    self.ray.get(next(gen), timeout=max(0.1, deadline - time.monotonic()))
                except StopIteration:
                    break
                except Exception:  # noqa: BLE001 - cancelled, or timed out: either way it is over
                    break

