"""Sweeps on a Dask cluster of separate processes (``dask scheduler``, ``dask worker``), each in an
empty working directory of its own, on 127.0.0.1, with the client's folders hidden from the workers
where a mount namespace can be had (root): the FMUs reach the workers as bytes, the table is the
serial run's bit for bit (refused cells, whose reasons are their own, included), a worker of
another version stops the sweep in one line, and (``-m slow``, also run by ``.ci/run``) a worker
killed mid-sweep loses only its cells' time.

Every wait is bounded: the cluster's start (:data:`~hpdob_fmu.sweep.process_cluster.START_TIMEOUT`)
and each sweep (:data:`SWEEP_TIMEOUT`).
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import os
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from hpdob_fmu.sweep import dask_cluster, table  # noqa: E402
from hpdob_fmu.sweep.cells import cell_id, expand  # noqa: E402
from hpdob_fmu.sweep.driver import context_of, run_sweep  # noqa: E402
from hpdob_fmu.sweep.process_cluster import ProcessCluster  # noqa: E402
from hpdob_fmu.sweep.run import WorkerMismatch  # noqa: E402
from hpdob_fmu.sweep.spec import load  # noqa: E402
from sweep_helpers import REFUSING, assert_own_messages, assert_same_table, sorted_rows  # noqa: E402

SWEEP_TIMEOUT = 240
"""Seconds a sweep on the cluster may take here (it takes a few)."""


def quiet(line):
    pass


def bounded(function, *args, **kwargs):
    """``function(*args, **kwargs)`` in a thread, failing the test after :data:`SWEEP_TIMEOUT` s."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        future = pool.submit(function, *args, **kwargs)
        try:
            return future.result(timeout=SWEEP_TIMEOUT)
        except concurrent.futures.TimeoutError:
            pytest.fail(f"the sweep on the cluster took more than {SWEEP_TIMEOUT} s")


def under(path, folder) -> bool:
    return Path(path).resolve().is_relative_to(Path(folder).resolve())


@pytest.fixture(scope="module")
def client_dir(tmp_path_factory):
    """The client's folder: sweep files and tables (hidden from the workers)."""
    folder = tmp_path_factory.mktemp("cluster_client")
    (folder / "refusing.toml").write_text(REFUSING)
    return folder


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, client_dir, fmu_dir):
    with ProcessCluster(tmp_path_factory.mktemp("cluster"), workers=2, hide=[client_dir, fmu_dir]) as running:
        yield running


@pytest.fixture(scope="module")
def serial(client_dir, fmu_dir):
    """The serial table of the refusing sweep (the reference of the cluster's)."""
    run_sweep(client_dir / "refusing.toml", client_dir / "serial", workers=0, fmu_dir=fmu_dir, log=quiet)
    rows = sorted_rows(client_dir / "serial")
    assert_own_messages(rows)
    return rows


def test_the_workers_share_no_folder_with_the_client(cluster, client_dir, fmu_dir):
    """Each worker runs in its own empty folder and keeps its files in its own local directory; the
    client's folders are hidden from them (an empty mount) where this machine allows it."""
    with distributed.Client(scheduler_file=str(cluster.scheduler_file), timeout=30) as client:
        cwd = client.run(os.getcwd)
        local = client.run(lambda dask_worker: dask_worker.local_directory)
        seen = client.run(lambda folders: [sorted(os.listdir(f)) for f in folders], [str(client_dir), str(fmu_dir)])
    assert len(cwd) == 2
    for address in cwd:
        assert under(cwd[address], cluster.root) and under(local[address], cluster.root)
        assert not any(under(local[address], f) or under(cwd[address], f) for f in (client_dir, fmu_dir))
        if cluster.hidden:
            assert seen[address] == [[], []]
    if not cluster.hidden:
        pytest.skip("no mount namespace here (not root, or no unshare): the workers could see the client's folders")
    assert os.listdir(client_dir) and os.listdir(fmu_dir)


def test_the_fmus_arrive_as_bytes_in_each_workers_own_folder(cluster, client_dir, fmu_dir):
    (client_dir / "plugin").mkdir()
    context = context_of(load(client_dir / "refusing.toml"), client_dir / "plugin", fmu_dir, "pythonfmu")
    shipment = dask_cluster.shipment(context)
    with distributed.Client(scheduler_file=str(cluster.scheduler_file), timeout=30) as client:
        client.register_plugin(shipment, name=shipment.name)

        def received(dask_worker):
            folder = dask_cluster.shipped_folder(dask_worker.local_directory, shipment.name)
            return str(folder), {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}

        try:
            copies = client.run(received)
        finally:
            client.unregister_worker_plugin(shipment.name)
        left = client.run(lambda dask_worker: dask_cluster.shipped_folder(dask_worker.local_directory,
                                                                          shipment.name).exists())
    assert len(copies) == 2 and len({folder for folder, _ in copies.values()}) == 2  # one copy per worker
    for folder, digests in copies.values():
        assert under(folder, cluster.root) and not under(folder, client_dir) and not under(folder, fmu_dir)
        assert digests == dict(context.fmus)  # every FMU of the system, byte for byte
    assert set(left.values()) == {False}  # removed with the plugin


def test_the_cluster_writes_the_serial_table_bit_for_bit(cluster, client_dir, fmu_dir, serial):
    out = bounded(run_sweep, client_dir / "refusing.toml", client_dir / "dask",
                  scheduler=str(cluster.scheduler_file), fmu_dir=fmu_dir, log=quiet)
    assert out.executor == "dask" and out.failures == () and out.statuses["refused"] == 4
    assert_same_table(serial, sorted_rows(client_dir / "dask"))
    parquet = table.read(client_dir / "dask" / table.PARQUET_NAME).sort("cell_id")
    assert parquet.columns == list(serial) and parquet["reason"].to_list() == serial["reason"]


def test_a_worker_of_another_version_stops_the_sweep_in_one_line(cluster, client_dir, fmu_dir, monkeypatch):
    from hpdob_fmu import __version__
    from hpdob_fmu.sweep import run

    monkeypatch.setattr(run, "__version__", "0.0.0.test")  # the client's claim; the workers have this checkout
    with pytest.raises(WorkerMismatch) as caught:
        bounded(run_sweep, client_dir / "refusing.toml", client_dir / "mismatch",
                scheduler=str(cluster.scheduler_file), fmu_dir=fmu_dir, log=quiet)
    message = str(caught.value)
    assert "\n" not in message and message.startswith("worker tcp://127.0.0.1:")
    assert f"has hpdob-fmu {__version__}, the client 0.0.0.test: install hpdob-fmu 0.0.0.test" in message
    assert table.done_ids(client_dir / "mismatch" / table.CSV_NAME) == set()


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_only_its_cells_time(tmp_path, client_dir, fmu_dir, serial, monkeypatch):
    """SIGKILL one of two workers when the second row arrives: the cells it held run on the other
    one, and the table is the serial run's (no failure)."""
    with ProcessCluster(tmp_path / "cluster", workers=2, hide=[client_dir, fmu_dir]) as cluster, \
            distributed.Client(scheduler_file=str(cluster.scheduler_file), timeout=30) as watcher:
        names = {address: info["name"] for address, info in watcher.scheduler_info()["workers"].items()}
        killed = {}
        append = table.TableWriter.append

        def append_and_kill(writer, row):
            append(writer, row)
            if writer.path.name == table.CSV_NAME and not killed and len(table.done_ids(writer.path)) == 2:
                processing = {a: keys for a, keys in watcher.processing().items() if keys}
                address = sorted(processing)[0]
                cluster.kill_worker(int(names[address][1:]))
                killed.update(address=address, cells={str(k).split("-")[3] for k in processing[address]})

        monkeypatch.setattr(table.TableWriter, "append", append_and_kill)
        out = bounded(run_sweep, client_dir / "refusing.toml", tmp_path / "dask",
                      scheduler=str(cluster.scheduler_file), fmu_dir=fmu_dir, log=quiet)
        alive = watcher.scheduler_info()["workers"]
    assert killed["cells"] and killed["address"] not in alive and len(alive) == 1
    assert out.failures == ()
    rows = sorted_rows(tmp_path / "dask")
    assert killed["cells"] <= set(rows["cell_id"])  # the killed worker's cells, run on the other one
    assert set(rows["cell_id"]) == {cell_id(c) for c in expand(load(client_dir / "refusing.toml"))}
    assert_same_table(serial, rows)
