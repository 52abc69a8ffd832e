"""The ``policies`` command of the CLI: the traffic-following policies hexbridge can see
(the built-ins and every entry point of the group ``hexbridge.policies``), or the ones
named on the command line (``file.py:Class``, ``package.module:Class``), each with
where it comes from, its params with their defaults and its docstring's first line."""

from __future__ import annotations

import argparse
import inspect

from .common import CliError


def add_commands(sub) -> None:
    p = sub.add_parser("policies", help="list the traffic-following policies (kt.mode = "
                                        "\"policy\"): name, origin, params, description")
    p.add_argument("specs", nargs="*", metavar="POLICY",
                   help="describe these instead (a registered name, package.module:Class "
                        "or path/file.py:Class, relative to the current folder)")
    p.set_defaults(func=_cmd_policies)


def describe(spec: str) -> dict[str, str]:
    """Name, origin, params (``a=1.0, b`` for a required ``b``) and the docstring's first
    line of the policy ``spec``; PolicyError if it cannot be found."""
    from ..model.policies import find_class, params_of
    from ..model.policies.loading import absolute_spec, short_name

    full = absolute_spec(spec, ".")
    cls, origin = find_class(full)
    known, any_kw = params_of(cls)
    params = [n if d is inspect.Parameter.empty else f"{n}={d!r}" for n, d in known.items()]
    if any_kw:
        params.append("**kwargs")
    doc = (inspect.getdoc(cls) or "").strip().splitlines()
    return {"name": short_name(full), "origin": origin, "params": ", ".join(params) or "-",
            "doc": doc[0] if doc else "(no docstring)"}


def _cmd_policies(args: argparse.Namespace) -> int:
    from ..errors import PolicyError
    from ..model.policies import BUILTINS, registered

    specs = list(args.specs) or list(dict.fromkeys([*BUILTINS, *sorted(registered())]))
    rows = []
    for spec in specs:
        try:
            rows.append(describe(spec))
        except PolicyError as exc:
            if args.specs:
                raise CliError(str(exc)) from None
            rows.append({"name": spec, "origin": "cannot be loaded", "params": "-",
                         "doc": str(exc)})
    for r in rows:
        print(f"{r['name']}  ({r['origin']})")
        print(f"    params: {r['params']}")
        print(f"    {r['doc']}")
    return 0
