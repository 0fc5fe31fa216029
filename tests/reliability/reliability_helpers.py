"""Helpers of the reliability tests (a uniquely named module, imported by the tests and conftest.py):
resident-memory probes, the cosim tests' reference configuration, and running the CLI."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import List, Sequence, Tuple

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
HERE = Path(__file__).resolve().parent


def load_module(name: str, path: Path) -> ModuleType:
    """Import the file ``path`` as module ``name`` (for the other test folders' conftest.py files).

    Parameters
    ----------
    name : str
        A unique module name (``conftest`` is taken by every test folder).
    path : pathlib.Path
        The Python file.
    """
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def rss_mb() -> float:
    """Resident set size of this process in MB (``VmRSS`` of ``/proc/self/status``)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


class RssProbe:
    """Resident memory sampled at fractions of a run: ``probe.sample(done / total)``.

    Also a stand-in for the master's progress bar (``update(n)``, ``close()``), so that a
    co-simulation samples its own memory every 1000 macro steps.
    """

    def __init__(self, total: int = 1) -> None:
        self.total = total
        self.done = 0
        self.samples: List[Tuple[float, float]] = [(0.0, rss_mb())]

    def sample(self, fraction: float) -> None:
        self.samples.append((fraction, rss_mb()))

    def update(self, n: int) -> None:
        self.done += n
        if self.done % max(self.total // 50, 1000) < n:
            self.sample(self.done / self.total)

    def close(self) -> None:
        self.sample(self.done / self.total)

    def at(self, fraction: float) -> float:
        """RSS of the first sample at or after ``fraction`` of the run."""
        return next(mb for f, mb in self.samples if f >= fraction)

    def growth(self, after: float = 0.2) -> float:
        """RSS growth in MB from ``after`` of the run to its end (the flat part of a bounded run)."""
        return max(mb for _, mb in self.samples) - self.at(after)

    def summary(self) -> str:
        return (f"RSS start {self.samples[0][1]:.1f} MB, 20% {self.at(0.2):.1f} MB, 50% {self.at(0.5):.1f} MB, "
                f"end {self.samples[-1][1]:.1f} MB, peak {max(mb for _, mb in self.samples):.1f} MB")


def hpdob_fmu(*args, cwd: Path, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess:
    """Run ``python -m hpdob_fmu ARGS`` as a user does and return the completed process."""
    return subprocess.run([sys.executable, "-m", "hpdob_fmu", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, **kwargs)


def hpdob_fmu_command(*args) -> List[str]:
    """The command line of ``python -m hpdob_fmu ARGS``."""
    return [sys.executable, "-m", "hpdob_fmu", *map(str, args)]


def read_csv(path: Path) -> np.ndarray:
    """A result CSV of ``hpdob-fmu simulate`` as a structured array (quoted header, ``time`` first)."""
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="", dtype=float)


def measurement_sequence(n: int, seed: int = 7) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``q(k)``, ``qd(k)``, ``u(k-1)`` for ``n`` samples: a slow drift with noise (only the observers see them).

    Parameters
    ----------
    n : int
        Number of samples.
    seed : int
        Seed of the noise.
    """
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    qd = 0.5 * np.sin(2 * np.pi * k / 20_000.0) + rng.normal(0.0, 1e-3, n)
    q = np.cumsum(qd) * 1e-4 + rng.normal(0.0, 1e-6, n)
    u = 0.3 * np.sin(2 * np.pi * k / 7_000.0) + rng.normal(0.0, 0.05, n)
    return q, qd, u


def command_output(result: subprocess.CompletedProcess) -> str:
    """Both streams of a finished command, for assertion messages."""
    return f"exit {result.returncode}\nstdout:\n{result.stdout[-2000:]}\nstderr:\n{result.stderr[-3000:]}"


def as_args(pairs: Sequence[Tuple[str, object]]) -> List[str]:
    """``[("a.b", 1)]`` -> ``["a.b", "1"]`` (for ``--start-values``)."""
    return [str(x) for pair in pairs for x in pair]
