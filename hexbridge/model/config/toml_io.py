"""TOML files: read with the error naming the file, and the minimal writer of the
resolved configs (tables, scalars, lists, inline tables)."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...errors import ConfigError


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; errors name the file and TOML's own message."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read ({exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from None


def dump_toml(data: Mapping[str, Any]) -> str:
    """Minimal TOML writer for resolved configs (tables, scalars, lists, inline tables)."""
    lines: list[str] = []
    scalars = {k: v for k, v in data.items() if not isinstance(v, Mapping)}
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    for k, v in scalars.items():
        lines.append(f"{k} = {toml_value(v)}")
    for name, tbl in tables.items():
        sub_scalars = {k: v for k, v in tbl.items() if not isinstance(v, Mapping)}
        lines.append("")
        lines.append(f"[{name}]")
        for k, v in sub_scalars.items():
            lines.append(f"{k} = {toml_value(v)}")
        for k, v in tbl.items():
            if isinstance(v, Mapping):
                lines.append(f"{k} = {toml_value(v)}")
    return "\n".join(lines) + "\n"


# a TOML basic string holds no raw control character but tab: escape them all, so that a
# free-text value (a study's description) with a newline is still valid, read back as is
_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n",
                 "\f": "\\f", "\r": "\\r"}


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(_TOML_ESCAPES.get(c) or (
            f"\\u{ord(c):04x}" if ord(c) < 32 or c == "\x7f" else c) for c in v) + '"'
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if v is None:
        return '""'
    raise TypeError(f"cannot write {type(v).__name__} to TOML")
