"""Run a hexbridge study on a SLURM cluster, its Dask workers started as batch jobs by
dask-jobqueue (docs/cluster.md).

Run it on the login node, in the environment hexbridge is installed in (on a file
system the compute nodes see under the same path), with the study folder on a shared
file system too:

    pip install -e ".[cluster]"          # dask-jobqueue
    python examples/slurm_study.py scenarios/studies/range.toml \\
        --out /shared/runs/range --jobs 4 --workers-per-job 8 --partition compute

Each job runs ``--workers-per-job`` Dask workers of one thread each (libsumo holds one
simulation per process); the study's runs go to them, and the study folder, its
``study.parquet`` and the report are written as by ``hexbridge study``. Running it again
resumes: finished runs are kept.
"""

from __future__ import annotations

import argparse
import os
import sys

import hexbridge


def make_cluster(args: argparse.Namespace):
    """The SLURM cluster: one job per ``--jobs``, each with ``--workers-per-job`` worker
    processes of one thread (``cores`` = ``processes``) and the environment of this
    script (its Python, ``OPENBLAS_NUM_THREADS=1``)."""
    from dask_jobqueue import SLURMCluster

    n = args.workers_per_job
    return SLURMCluster(
        queue=args.partition,
        account=args.account,
        cores=n,                      # n cores per job ...
        processes=n,                  # ... and n worker processes: one thread each
        memory=f"{args.memory_gb_per_worker * n}GB",
        walltime=args.walltime,
        python=sys.executable,        # the workers run this environment's hexbridge
        job_script_prologue=["export OPENBLAS_NUM_THREADS=1"],
        log_directory=args.logs,
    )


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study", help="study TOML file")
    p.add_argument("--out", required=True, help="study folder, on a shared file system")
    p.add_argument("--jobs", type=int, default=2, help="SLURM jobs (default 2)")
    p.add_argument("--workers-per-job", type=int, default=8,
                   help="worker processes (and cores) per job (default 8)")
    p.add_argument("--memory-gb-per-worker", type=int, default=2,
                   help="memory per worker, GB (default 2)")
    p.add_argument("--walltime", default="02:00:00", help="per job (default 02:00:00)")
    p.add_argument("--partition", default=None, help="SLURM partition (default: the site's)")
    p.add_argument("--account", default=None, help="SLURM account (default: none given)")
    p.add_argument("--logs", default="slurm-logs", help="the jobs' log folder")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    from distributed import Client

    with make_cluster(args) as cluster:
        cluster.scale(jobs=args.jobs)
        with Client(cluster) as client:
            # hexbridge hands out one run per worker thread it sees and tops up as runs
            # finish: wait for the workers, so that the first runs go to all of them
            client.wait_for_workers(args.jobs * args.workers_per_job)
        result = hexbridge.run_study(args.study, os.path.abspath(args.out),
                                     scheduler=cluster.scheduler_address,
                                     progress=lambda done, total, row: print(
                                         f"{done}/{total} {row['config']} s{row['seed']}: "
                                         f"{row['status']}", flush=True))
    print(f"{result.ran} runs, {len(result.table)} in {result.study_dir}; "
          f"hexbridge report {result.study_dir}")
    return 1 if (result.table["status"] == "error").any() else 0


if __name__ == "__main__":
    sys.exit(main())
