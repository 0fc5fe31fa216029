"""``hpdob-fmu sweep SPEC --dest DIR [args]`` on a Dask LocalCluster of 2 worker processes (CI)."""

import sys

from dask.distributed import LocalCluster

from hpdob_fmu import cli

if __name__ == "__main__":
    spec, dest, *rest = sys.argv[1:]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        sys.exit(cli.main(["sweep", spec, "--dest", dest, "--scheduler", cluster.scheduler_address, *rest]))
