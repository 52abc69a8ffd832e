"""Finding, importing and constructing a policy named by ``kt.policy`` (docs/policies.md).

A policy is named by an entry point of the group ``hexbridge.policies`` (the built-ins
``fixed`` and ``curve`` first), by ``package.module:Class``, or by ``path/file.py:Class``
(a relative path is relative to the scenario file; the loaders make it absolute). Every
failure is a :class:`~hexbridge.errors.PolicyError` of one line naming the policy and
the method; the original exception is its ``__cause__`` (for the run's error log).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from ...errors import PolicyError
from .builtin import Curve, Fixed

GROUP = "hexbridge.policies"
BUILTINS: dict[str, type] = {"fixed": Fixed, "curve": Curve}
VAR_KEYWORD = inspect.Parameter.VAR_KEYWORD


def is_file_spec(spec: str) -> bool:
    """``path/file.py:Class``."""
    path, sep, _cls = spec.rpartition(":")
    return bool(sep) and path.endswith(".py")


def absolute_spec(spec: Any, folder: str | Path) -> Any:
    """``spec`` with a relative file path made absolute against ``folder`` (anything else
    is returned as it is)."""
    if not isinstance(spec, str) or not is_file_spec(spec):
        return spec
    path, _, cls = spec.rpartition(":")
    p = Path(path).expanduser()
    if not p.is_absolute():
        p = (Path(folder) / p).resolve()
    return f"{p}:{cls}"


def spec_of(kt: Any) -> tuple[str, dict[str, Any]]:
    """The policy and params a ``[kt]`` section names: ``fixed``/``adaptive`` mean the
    built-ins ``fixed`` (value) and ``curve`` (k_max, slope, intercept)."""
    if kt.mode == "fixed":
        return "fixed", {"value": kt.value}
    if kt.mode == "adaptive":
        return "curve", {"k_max": kt.k_max, "slope": kt.slope, "intercept": kt.intercept}
    return kt.policy, dict(kt.params)


@dataclass
class LoadedPolicy:
    """A constructed policy and what the run folder records of it."""

    instance: Any
    name: str
    origin: str
    params: dict[str, Any]
    source_sha256: str
    builtin: str | None = None  # "fixed" or "curve" when it is that built-in, as given
    following: Any = field(default=None, repr=False)
    uses_density: bool = True

    def record(self) -> dict[str, Any]:
        """What ``config.resolved.toml`` and ``run.json`` say of the policy (a default
        that TOML cannot hold, such as None or an array, as its repr)."""
        return {"name": self.name, "origin": self.origin,
                "params": {k: _plain(v) for k, v in self.params.items()},
                "source_sha256": self.source_sha256}


def _plain(v: Any) -> Any:
    if isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, (list, tuple)) and all(isinstance(x, (bool, int, float, str)) for x in v):
        return list(v)
    return repr(v)


def short_name(spec: str) -> str:
    """The name a policy goes by in messages and reports: ``file.py:Class`` without the
    folder for a file, the spec itself otherwise."""
    if is_file_spec(spec):
        path, _, cls = spec.rpartition(":")
        return f"{Path(path).name}:{cls}"
    return spec


def _fail(name: str, method: str, what: str, cause: BaseException | None = None
          ) -> PolicyError:
    err = PolicyError(f"policy {short_name(name)!r}, {method}: {what}")
    err.__cause__ = cause
    return err


def _from_file(spec: str) -> tuple[type, str]:
    path, _, cls_name = spec.rpartition(":")
    p = Path(path)
    if not p.is_file():
        raise _fail(spec, "import", f"no such file {p}")
    digest = hashlib.sha256(str(p.resolve()).encode()).hexdigest()[:16]
    mod_name = f"hexbridge_policy_{p.stem}_{digest}"
    mod = sys.modules.get(mod_name)
    if mod is None or getattr(mod, "__file__", None) != str(p):
        loader_spec = importlib.util.spec_from_file_location(mod_name, p)
        assert loader_spec is not None and loader_spec.loader is not None
        mod = importlib.util.module_from_spec(loader_spec)
        sys.modules[mod_name] = mod  # dataclasses and pickling look the module up
        try:
            loader_spec.loader.exec_module(mod)
        except Exception as exc:
            sys.modules.pop(mod_name, None)
            raise _fail(spec, "import", f"{p} raised {type(exc).__name__}: {exc}", exc) from exc
    return _attr(mod, cls_name, spec), f"file {p}:{cls_name}"


def _attr(mod: Any, cls_name: str, spec: str) -> type:
    obj = getattr(mod, cls_name, None)
    if obj is None:
        raise _fail(spec, "import", f"{mod.__name__} has no {cls_name!r}")
    if not inspect.isclass(obj):
        raise _fail(spec, "import", f"{cls_name!r} is not a class")
    return obj


def _from_module(spec: str) -> tuple[type, str]:
    mod_name, _, cls_name = spec.partition(":")
    try:
        mod = importlib.import_module(mod_name)
    except Exception as exc:
        raise _fail(spec, "import", f"cannot import {mod_name} ({type(exc).__name__}: "
                                    f"{exc})", exc) from exc
    return _attr(mod, cls_name, spec), f"module {spec}"


def registered() -> dict[str, Any]:
    """The entry points of the group ``hexbridge.policies`` by name."""
    return {ep.name: ep for ep in entry_points(group=GROUP)}


def _from_entry_point(name: str) -> tuple[type, str]:
    eps = registered()
    if name not in eps:
        known = ", ".join(sorted({*BUILTINS, *eps}))
        raise _fail(name, "import", f"no policy of that name is registered (entry-point "
                                    f"group {GROUP}: {known}); or give package.module:Class "
                                    f"or file.py:Class")
    ep = eps[name]
    try:
        obj = ep.load()
    except Exception as exc:
        raise _fail(name, "import", f"entry point {ep.value} raised {type(exc).__name__}: "
                                    f"{exc}", exc) from exc
    if not inspect.isclass(obj):
        raise _fail(name, "import", f"entry point {ep.value} is not a class")
    dist = getattr(ep, "dist", None)
    where = f" ({dist.name} {dist.version})" if dist is not None else ""
    return obj, f"entry point {ep.value}{where}"


def find_class(spec: str) -> tuple[type, str]:
    """The class ``spec`` names and where it came from (PolicyError if none)."""
    if spec in BUILTINS:
        cls = BUILTINS[spec]
        return cls, f"built-in {cls.__module__}:{cls.__name__}"
    if is_file_spec(spec):
        return _from_file(spec)
    if ":" in spec:
        return _from_module(spec)
    return _from_entry_point(spec)


def params_of(cls: type) -> tuple[dict[str, Any], bool]:
    """The constructor's params with their defaults (``inspect.Parameter.empty`` for a
    required one), and whether it takes any keyword (``**kwargs``)."""
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return {}, True
    out = {n: p.default for n, p in sig.parameters.items()
           if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    return out, any(p.kind == VAR_KEYWORD for p in sig.parameters.values())


def source_hash(cls: type) -> str:
    """sha256 of the file that defines ``cls`` ("" when it has none)."""
    try:
        path = inspect.getsourcefile(cls)
        return hashlib.sha256(Path(path).read_bytes()).hexdigest() if path else ""
    except (TypeError, OSError):
        return ""


def construct(cls: type, spec: str, params: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """``cls(**params)`` with unknown and missing params named; returns the instance and
    the params in effect (the defaults included)."""
    known, any_kw = params_of(cls)
    unknown = sorted(set(params) - set(known))
    if unknown and not any_kw:
        allowed = ", ".join(known) or "none"
        raise _fail(spec, "__init__", f"unknown param {unknown[0]!r} in kt.params; its "
                                      f"params are {allowed}")
    missing = [n for n, d in known.items() if d is inspect.Parameter.empty and n not in params]
    if missing:
        raise _fail(spec, "__init__", f"param {missing[0]!r} is required: give it in "
                                      f"kt.params")
    try:
        inst = cls(**params)
    except Exception as exc:
        raise _fail(spec, "__init__", f"raised {type(exc).__name__}: {exc}", exc) from exc
    effective = {n: d for n, d in known.items() if d is not inspect.Parameter.empty}
    effective.update(params)
    return inst, effective


def load_policy(kt: Any) -> LoadedPolicy:
    """The policy of a validated ``[kt]`` section, constructed for one run."""
    spec, params = spec_of(kt)
    cls, origin = find_class(spec)
    if not callable(getattr(cls, "kt", None)):
        raise _fail(spec, "kt", "the class has no method kt(obs)")
    inst, effective = construct(cls, spec, params)
    following = getattr(inst, "following", None)
    if following is not None and not callable(following):
        raise _fail(spec, "following", "is not a method following(share, kt)")
    builtin = spec if spec in BUILTINS else None
    return LoadedPolicy(inst, short_name(spec), origin, effective, source_hash(cls), builtin,
                        following, bool(getattr(inst, "uses_density", True)))
