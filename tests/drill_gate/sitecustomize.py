"""Test-only gate for the study fault drills (tests/test_study_faults.py).

A drill starts ``hexbridge study`` with this folder on ``PYTHONPATH`` and
``HEXBRIDGE_DRILL_GATE`` naming an empty folder. Every Dask worker process (a
process of the study) then holds each run it
executes in flight, in the middle of its real SUMO simulation, until the drill
lets it go.

The study's own process gets the same wrapper and never calls it (its workers run
the simulations).

* at the first controller step, SUMO running and its output files open, the run
  writes ``<gate>/<tag>.inflight`` (JSON: run folder name, worker pid, tag);
* it waits until ``<gate>/<tag>.go`` exists, then goes on as usual.

So the drill decides when each run proceeds and whom to SIGKILL, instead of
racing the runs with a clock: the same sequence of events on every machine.

``HEXBRIDGE_DRILL_GATE_ARRIVED=N`` (default 0) holds the run at the first controller
step at which at least N aircraft have arrived instead: the SIGINT drill of
``hexbridge run`` (tests/test_faults.py) interrupts a run there, in the middle of its
traffic, whatever the machine's speed.

``HEXBRIDGE_DRILL_GATE_CLOSE=1`` also holds the study's own process when it first closes
its Dask cluster (after Ctrl-C, before the runs in flight are stopped): it writes
``<gate>/study-close.waiting`` and waits for ``<gate>/study-close.go``, so that a drill
can let a held run finish during the interrupt.
"""

from __future__ import annotations

import os

_GATE = os.environ.get("HEXBRIDGE_DRILL_GATE")
_ARRIVED = int(os.environ.get("HEXBRIDGE_DRILL_GATE_ARRIVED", "0"))
_CLOSE = os.environ.get("HEXBRIDGE_DRILL_GATE_CLOSE") == "1"

if _GATE:
    import functools
    import json
    import time
    import uuid
    from pathlib import Path

    import hexbridge.sim.run as _sim

    _run_scenario = _sim.run_scenario

    @functools.wraps(_run_scenario)
    def _gated_run_scenario(sc, out_dir=None, **kw):
        gate = Path(_GATE)
        run = Path(out_dir).name if out_dir is not None else sc.name
        user_progress = kw.get("progress")
        armed = [True]

        def progress(t, arrived, total):
            if armed[0] and arrived >= _ARRIVED:
                armed[0] = False
                tag = f"{run}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
                tmp = gate / f"{tag}.tmp"
                tmp.write_text(json.dumps({"run": run, "pid": os.getpid(), "tag": tag}))
                tmp.rename(gate / f"{tag}.inflight")
                go = gate / f"{tag}.go"
                while not go.exists():  # the drill writes it, or kills this process
                    time.sleep(0.01)
            if user_progress is not None:
                user_progress(t, arrived, total)

        kw["progress"] = progress
        return _run_scenario(sc, out_dir, **kw)

    _sim.run_scenario = _gated_run_scenario

if _GATE and _CLOSE:
    import hexbridge.study.cluster as _cluster

    _close = _cluster.StudyDask.close
    _waited = [False]

    def _gated_close(self):
        if not _waited[0] and self.client is not None:
            _waited[0] = True
            gate = Path(_GATE)
            (gate / "study-close.waiting").write_text(str(os.getpid()))
            while not (gate / "study-close.go").exists():
                time.sleep(0.01)
        return _close(self)

    _cluster.StudyDask.close = _gated_close
