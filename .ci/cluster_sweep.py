"""CI: ``hpdob-fmu sweep SPEC --scheduler FILE`` on a Dask cluster of separate processes.

A scheduler and two workers start as ``dask scheduler`` and ``dask worker`` commands, each in an
empty folder of its own, on 127.0.0.1, with WORK (the client's folder: the sweep file's copy, the
tables, the FMUs) hidden from the workers by an empty mount where the machine allows it; the
sweep's table must equal, bit for bit, the serial one and the local pool's (WORK/serial, WORK/pool).

    python .ci/cluster_sweep.py SPEC WORK
"""

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import polars as pl

from hpdob_fmu.sweep.process_cluster import ProcessCluster

SWEEP_TIMEOUT = 600


def sweep(*arguments: str) -> None:
    command = [sys.executable, "-m", "hpdob_fmu", "sweep", *arguments]
    subprocess.run(command, check=True, timeout=SWEEP_TIMEOUT)


def main(spec: str, work: str) -> int:
    work_dir = Path(work).resolve()
    work_dir.mkdir(parents=True, exist_ok=True)
    spec_copy = work_dir / Path(spec).name  # the client's own copy: the workers cannot see it either
    shutil.copyfile(spec, spec_copy)
    sweep(str(spec_copy), "--dest", str(work_dir / "pool"), "--workers", "2")
    fmus = str(work_dir / "pool" / "fmus")
    sweep(str(spec_copy), "--dest", str(work_dir / "serial"), "--workers", "0", "--fmu-dir", fmus)
    with tempfile.TemporaryDirectory(prefix="hpdob-ci-cluster-") as root, \
            ProcessCluster(Path(root), workers=2, hide=[work_dir]) as cluster:
        print(f"cluster: scheduler {cluster.address}, 2 workers in {root}, the client's folder "
              f"{'hidden from them' if cluster.hidden else 'NOT hidden (no mount namespace here)'}", flush=True)
        sweep(str(spec_copy), "--dest", str(work_dir / "cluster"), "--scheduler", str(cluster.scheduler_file),
              "--fmu-dir", fmus)
    tables = {name: pl.read_parquet(work_dir / name / "sweep.parquet").sort("cell_id")
              for name in ("serial", "pool", "cluster")}
    serial = tables["serial"]
    different = [name for name, frame in tables.items() if not frame.equals(serial, null_equal=True)]
    refused = serial.filter(pl.col("status") == "refused").height
    if different or not refused:
        print(f"CI: the cluster sweep: tables of {different} differ from the serial one, or no refused cell "
              f"({refused})", file=sys.stderr)
        return 1
    print(f"cluster sweep: {serial.height} cells ({refused} refused): the serial, pool and cluster tables are "
          "equal bit for bit, reasons included")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
