"""The ``if __name__ == "__main__":`` guard a script needs around a study.

A local Dask cluster starts its workers with multiprocessing's *spawn*: each worker
imports the main script again (as ``__mp_main__``) before it works. A script that
calls ``hexbridge.run_study`` at its top level, outside such a guard, then runs again
in every worker: its runs run twice, a worker finds the run folder locked, and Dask
ends with "Nanny failed to start". :func:`check_main_guard` finds that case before any
worker starts (from the calling frames and the script's source), and a worker that
re-imports such a script anyway, and raises one line saying what to add.
"""

from __future__ import annotations

import ast
import multiprocessing
import sys
from pathlib import Path
from types import FrameType

from ..errors import StudyError

GUARD = 'if __name__ == "__main__":'


def _message(where: str) -> str:
    return (f"{where} calls run_study outside {GUARD!r}: the study's worker processes "
            f"import the script again and would run it again; put the script's calls "
            f"under {GUARD!r} (see examples/run_study_demo.py)")


def _is_main_test(test: ast.expr) -> bool:
    """Whether ``test`` is ``__name__ == "__main__"`` (either side)."""
    if not (isinstance(test, ast.Compare) and len(test.ops) == 1
            and isinstance(test.ops[0], ast.Eq)):
        return False
    sides = [test.left, test.comparators[0]]
    names = [s for s in sides if isinstance(s, ast.Name) and s.id == "__name__"]
    consts = [s for s in sides if isinstance(s, ast.Constant) and s.value == "__main__"]
    return len(names) == 1 and len(consts) == 1


def _guarded_lines(source: str) -> list[tuple[int, int]]:
    """The line ranges of the bodies of the module's top-level main guards."""
    ranges = []
    for node in ast.parse(source).body:
        if isinstance(node, ast.If) and _is_main_test(node.test) and node.body:
            ranges.append((node.body[0].lineno, node.body[-1].end_lineno or node.lineno))
    return ranges


def _top_level_frame(module_globals: dict) -> FrameType | None:
    """The outermost frame running the top level of the module whose globals these are."""
    frame: FrameType | None = sys._getframe(1)
    found = None
    while frame is not None:
        if frame.f_globals is module_globals and frame.f_code.co_name == "<module>":
            found = frame
        frame = frame.f_back
    return found


def _main_script_is_reimported() -> bool:
    """Whether spawn imports the main module again in a child (multiprocessing.spawn
    does for a script, and for ``python -m mod`` unless mod is a package's
    ``__main__``)."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    name = getattr(spec, "name", None)
    if name is not None:
        return not (name == "__main__" or name.endswith(".__main__"))
    path = getattr(main, "__file__", None)
    return path is not None and Path(path).stem != "ipython"


def check_main_guard() -> None:
    """Raise StudyError when a local cluster's workers would run the calling script
    again: called at the top level of the main script outside a main guard, or from a
    worker that is re-importing the script (``__mp_main__``)."""
    mp_main = sys.modules.get("__mp_main__")
    if multiprocessing.current_process().name != "MainProcess" and mp_main is not None:
        if _top_level_frame(vars(mp_main)) is not None:
            raise StudyError(_message(str(getattr(mp_main, "__file__", "the script"))))
        return
    main = sys.modules.get("__main__")
    if main is None or not _main_script_is_reimported():
        return
    frame = _top_level_frame(vars(main))
    path = getattr(main, "__file__", None)
    if frame is None or path is None:
        return
    if Path(frame.f_code.co_filename).resolve() != Path(path).resolve():
        return
    try:
        ranges = _guarded_lines(Path(path).read_text(encoding="utf-8"))
    except (OSError, SyntaxError, ValueError):  # no source to read: nothing to tell
        return
    line = frame.f_lineno
    if not any(lo <= line <= hi for lo, hi in ranges):
        exc = StudyError(_message(f"{path} (line {line})"))
        _one_line_if_uncaught(exc)
        raise exc


def _one_line_if_uncaught(exc: BaseException) -> None:
    """Python reports ``exc``, should the script not catch it, in one line (its type and
    message) instead of a traceback through hexbridge: the call is at the script's top
    level, the message says where; any other uncaught exception is reported as before."""
    previous = sys.excepthook

    def hook(tp, value, tb) -> None:  # type: ignore[no-untyped-def]
        if value is exc:
            sys.stderr.write(f"{tp.__module__}.{tp.__qualname__}: {value}\n")
        else:
            previous(tp, value, tb)

    sys.excepthook = hook
