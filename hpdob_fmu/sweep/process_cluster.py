"""A Dask cluster of separate processes on this machine, started as ``dask scheduler`` and
``dask worker`` start them on a real cluster: for the tests, CI and ``benchmarks/sweep.py``, and to
try ``hpdob-fmu sweep --scheduler`` without one.

Unlike ``dask.distributed.LocalCluster`` (whose workers are children of the client, with its
working directory and its imports), each process here runs the ``dask`` command in an empty
working directory of its own, listens on 127.0.0.1 only and finds the scheduler through a
scheduler file; each worker keeps its files in its own local directory.  ``hide`` lists folders
the workers must not see (the client's sweep folder, its FMUs): where this process may make a
mount namespace (root, ``unshare``), each worker runs in one with an empty tmpfs mounted over each
of them, so a worker that looked for a client's path would find nothing.  Every wait has a
timeout, and the processes stop by themselves if left behind (the scheduler after
:data:`IDLE_TIMEOUT` s without work, a worker :data:`DEATH_TIMEOUT` s after losing the scheduler).
"""

from __future__ import annotations

import functools
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import List, Optional, Sequence

from ..core.errors import UsageError

START_TIMEOUT = 120
"""Seconds for the scheduler to write its file and for every worker to join."""
IDLE_TIMEOUT = 900
DEATH_TIMEOUT = 60


@functools.lru_cache(maxsize=None)
def can_hide() -> bool:
    """Whether workers can run in a mount namespace of their own (tried once: root, ``unshare`` and
    the right to mount, which a container may withhold)."""
    if not (sys.platform.startswith("linux") and os.geteuid() == 0 and shutil.which("unshare")):
        return False
    with tempfile.TemporaryDirectory(prefix="hpdob-hide-probe-") as folder:
        try:
            return subprocess.run(_hidden(["true"], [Path(folder)]), stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, timeout=30).returncode == 0
        except (OSError, subprocess.TimeoutExpired):
            return False


def _hidden(command: List[str], hide: Sequence[Path]) -> List[str]:
    """``command`` in a new mount namespace with an empty tmpfs over each folder of ``hide``."""
    mounts = " && ".join(f"mount -t tmpfs -o size=1m hidden {shlex.quote(str(p))}" for p in hide)
    return ["unshare", "--mount", "--propagation", "private", "sh", "-c", f'{mounts} && exec "$@"', "sh", *command]


class ProcessCluster:
    """A scheduler and ``workers`` single-threaded workers, each its own process (module docstring).

    Use as a context manager; :attr:`scheduler_file` is what ``--scheduler`` takes.
    """

    def __init__(self, root: Path, workers: int = 2, hide: Sequence[Path] = (), nanny: bool = False) -> None:
        self.root = Path(root)
        self.n_workers = workers
        self.hide = [Path(p).resolve() for p in hide] if hide and can_hide() else []
        self.nanny = nanny
        self.scheduler_file = self.root / "scheduler" / "scheduler.json"
        self.scheduler: Optional[subprocess.Popen] = None
        self.workers: List[subprocess.Popen] = []

    @property
    def hidden(self) -> bool:
        """Whether the workers run with the ``hide`` folders hidden."""
        return bool(self.hide)

    def _start(self, name: str, arguments: List[str], hide: Sequence[Path] = ()) -> subprocess.Popen:
        folder = self.root / name
        folder.mkdir(parents=True)
        command = [sys.executable, "-m", "dask", *arguments]
        log = open(folder.parent / f"{name}.log", "wb")  # beside the folder: the folder stays empty
        try:
            return subprocess.Popen(_hidden(command, hide) if hide else command, cwd=folder, stdout=log,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        finally:
            log.close()

    def start(self) -> "ProcessCluster":
        """Start the scheduler, then the workers; return when all have joined (or raise)."""
        self.root.mkdir(parents=True, exist_ok=True)
        self.scheduler = self._start("scheduler", [
            "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
            "--scheduler-file", str(self.scheduler_file), "--idle-timeout", str(IDLE_TIMEOUT)])
        self._wait(lambda: self.scheduler_file.is_file() and self.scheduler_file.stat().st_size > 0,
                   "the scheduler to write its scheduler file")
        for i in range(self.n_workers):
            self.add_worker(i)
        self.wait_for_workers(self.n_workers)
        return self

    def add_worker(self, i: int) -> subprocess.Popen:
        """Start worker number ``i`` (its folder ``worker<i>``, its local directory inside)."""
        local = self.root / f"worker{i}" / "local"
        process = self._start(f"worker{i}", [
            "worker", "--scheduler-file", str(self.scheduler_file), "--host", "127.0.0.1", "--nthreads", "1",
            "--nworkers", "1", "--nanny" if self.nanny else "--no-nanny", "--no-dashboard", "--name", f"w{i}",
            "--local-directory", str(local), "--death-timeout", str(DEATH_TIMEOUT)], self.hide)
        self.workers.append(process)
        return process

    @property
    def address(self) -> str:
        """The scheduler's address, from its file."""
        return json.loads(self.scheduler_file.read_text())["address"]

    def wait_for_workers(self, n: int) -> None:
        """Return when ``n`` workers have joined the scheduler (:class:`UsageError` after the timeout)."""
        from distributed import Client  # the dask extra: only the cluster's users import it

        with Client(scheduler_file=str(self.scheduler_file), timeout=START_TIMEOUT) as client:
            try:
                client.wait_for_workers(n, timeout=START_TIMEOUT)
            except TimeoutError:
                raise UsageError(f"{len(client.scheduler_info()['workers'])} of {n} Dask workers joined within "
                                 f"{START_TIMEOUT} s; their logs: {self.root}/worker*.log") from None

    def _wait(self, ready, what: str) -> None:
        deadline = time.monotonic() + START_TIMEOUT
        while not ready():
            if self.scheduler is not None and self.scheduler.poll() is not None:
                raise UsageError(f"the Dask scheduler exited ({self.scheduler.returncode}) before {what}; "
                                 f"its log: {self.root}/scheduler.log")
            if time.monotonic() > deadline:
                raise UsageError(f"timed out after {START_TIMEOUT} s waiting for {what}")
            time.sleep(0.05)

    def kill_worker(self, i: int) -> None:
        """SIGKILL worker ``i``, as a machine that dies would (no goodbye to the scheduler)."""
        os.killpg(self.workers[i].pid, signal.SIGKILL)
        self.workers[i].wait(timeout=30)

    def stop(self) -> None:
        """End every process (SIGTERM, then SIGKILL after 10 s)."""
        processes = [p for p in self.workers + [self.scheduler] if p is not None]
        for process in processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=10)

    def __enter__(self) -> "ProcessCluster":
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc) -> None:
        self.stop()
