"""Where a limited study run's instructions go, per function, counted by the CPU.

    python benchmarks/instruction_profile.py
    python benchmarks/instruction_profile.py hexbridge.sim.planner:Planner:decide \\
        hexbridge.model.router:Router:plan            # MODULE:CLASS:FUNCTION (CLASS may be empty)

Under load, CPU times of the same run differ by 40%; the user-space instructions a
run executes hardly move (two runs within 0.05%), so this counts them: a
``perf_event_open`` counter of this thread (Linux; ``perf_event_paranoid`` must allow
it), read before and after each call of the named functions (inclusive counts; the
reading adds about 2,000 instructions to each call). One run of the
fixed-vs-adaptive-limited study's adaptive configuration (seed 1, lean outputs), in
process, after the imports a study worker has paid already.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import struct
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = [
    "hexbridge.sumo.adapter:SumoAdapter:start", "hexbridge.sumo.adapter:SumoAdapter:_step",
    "hexbridge.sim.controller:Controller:step", "hexbridge.sim.planner:Planner:decide",
    "hexbridge.model.router:Router:plan", "hexbridge.sim.planner:Planner:view_and_costs",
    "hexbridge.sim.controller:Controller:sample", "hexbridge.sim.run::write_tables",
    "hexbridge.sim.entry:EntryQueue:admit", "hexbridge.sim.clock:EventClock:next_step",
    "hexbridge.sim.clock:EventClock:due",
]
BASE = ["holding.max_in_airspace=40", "routing.view=windowed", "routing.window_s=500.0",
        "kt.mode=adaptive", "kt.range_miles=50.0", "seed=1"]


class _Attr(ctypes.Structure):
    _fields_ = [("type", ctypes.c_uint32), ("size", ctypes.c_uint32),
                ("config", ctypes.c_uint64), ("sample_period", ctypes.c_uint64),
                ("sample_type", ctypes.c_uint64), ("read_format", ctypes.c_uint64),
                ("flags", ctypes.c_uint64), ("pad", ctypes.c_uint8 * 64)]


def instruction_counter():
    """A function returning this thread's user-space instructions so far."""
    libc = ctypes.CDLL(None, use_errno=True)
    attr = _Attr(type=0, size=ctypes.sizeof(_Attr), config=1)  # HARDWARE, INSTRUCTIONS
    attr.flags = (1 << 5) | (1 << 6)  # exclude_kernel, exclude_hv
    fd = libc.syscall(298, ctypes.byref(attr), 0, -1, -1, 0)  # perf_event_open (x86_64)
    if fd < 0:
        raise SystemExit(f"perf_event_open failed: {os.strerror(ctypes.get_errno())}")
    return lambda: struct.unpack("q", os.read(fd, 8))[0]


def main() -> None:
    specs = sys.argv[1:] or DEFAULT
    read = instruction_counter()
    import pandas  # noqa: F401  (a worker has imported them before its runs)
    import pyarrow  # noqa: F401

    from hexbridge.model.config import load_scenario, parse_override
    from hexbridge.sim.run import network_for, run_scenario

    acc: dict[str, list[int]] = {}
    for spec in specs:
        mod, cls, name = spec.split(":")
        m = importlib.import_module(mod)
        owner = getattr(m, cls) if cls else m
        f = getattr(owner, name)
        key = acc.setdefault(f"{cls}.{name}" if cls else name, [0, 0])

        def counted(*a, _f=f, _key=key, **kw):
            c0 = read()
            try:
                return _f(*a, **kw)
            finally:
                _key[0] += read() - c0
                _key[1] += 1
        setattr(owner, name, counted)
    sc = load_scenario(ROOT / "scenarios" / "paper.toml", dict(parse_override(s) for s in BASE))
    with tempfile.TemporaryDirectory(prefix="hexinstr-") as d:
        c0 = read()
        run_scenario(sc, d + "/run", net_dir=network_for(sc), copy_net=False, outputs="lean")
        total = read() - c0
    print(f"run_scenario: {total / 1e9:.2f} G instructions")
    for k, (v, n) in sorted(acc.items(), key=lambda x: -x[1][0]):
        print(f"  {k:<34} {v / 1e6:7.0f} M {100 * v / total:5.1f}%  {n:6d} calls  "
              f"{v / max(n, 1) / 1e3:7.1f} K a call")


if __name__ == "__main__":
    main()
