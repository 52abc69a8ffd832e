"""examples/slurm_study.py (docs/cluster.md): the batch script dask-jobqueue would submit
to SLURM starts one-thread workers in this environment. Its job script is rendered, not
submitted: there is no SLURM here; the script's runs on a real cluster are not tested."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _example():
    spec = importlib.util.spec_from_file_location("slurm_study",
                                                  REPO / "examples" / "slurm_study.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_job_script_starts_one_thread_workers_of_this_python(tmp_path):
    pytest.importorskip("dask_jobqueue", reason="the cluster extra: pip install -e '.[cluster]'")
    ex = _example()
    args = ex.parse_args(["scenarios/studies/range.toml", "--out", str(tmp_path / "o"),
                          "--jobs", "3", "--workers-per-job", "4", "--partition", "compute",
                          "--logs", str(tmp_path / "logs")])
    with ex.make_cluster(args) as cluster:
        script = cluster.job_script()
    assert "#SBATCH -p compute" in script and "#SBATCH --cpus-per-task=4" in script
    assert "export OPENBLAS_NUM_THREADS=1" in script
    worker = next(ln for ln in script.splitlines() if "dask_worker" in ln)
    assert worker.startswith(sys.executable + " ")
    assert "--nthreads 1" in worker and "--nworkers 4" in worker


def test_the_docs_page_shows_the_example_itself():
    page = (REPO / "docs" / "cluster.md").read_text(encoding="utf-8")
    assert '--8<-- "examples/slurm_study.py"' in page
