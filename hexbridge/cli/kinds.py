"""What a file or folder given to a command is, so that the wrong kind gets one line
naming what it is and which command takes it ("this is a study file: use hexbridge
study"), instead of the first key the wrong loader does not know."""

from __future__ import annotations

from pathlib import Path

from ..outputs import RESOLVED_CONFIG, RUN_MARKER, STUDY_RESOLVED, STUDY_TABLE
from .common import CliError

# the top-level keys only study files have (a scenario's are its sections, name, seed)
_STUDY_KEYS = ("kind", "base", "base_overrides", "configs", "comparisons", "variants",
               "studies", "claims", "calibration", "seeds", "rows", "volumes")
# the command that takes each kind of TOML file
COMMAND_OF = {"scenario": "hexbridge run", "comparison": "hexbridge study",
              "audit": "hexbridge study", "claims": "hexbridge study",
              "calibration": "hexbridge calibrate", "regimes": "hexbridge study"}
NETWORK_META = "netgen.json"  # = hexbridge.sumo.netgen.META_FILE (no import of sumolib)
AUDIT_PLAN = "audit.json"  # = hexbridge.study.audit.AUDIT_PLAN


def toml_kind(path: str | Path) -> str | None:
    """``scenario``, or the study kind (``comparison``, ``calibration``, ``audit``,
    ``claims``, ``regimes``) of a TOML file; None when it cannot be read (its loader says why)."""
    import tomllib

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    if not any(k in data for k in _STUDY_KEYS):
        return "scenario"
    kind = data.get("kind", "comparison")
    return kind if kind in COMMAND_OF and kind != "scenario" else "comparison"


def _what(kind: str) -> str:
    return {"scenario": "a scenario file", "comparison": "a study file",
            "audit": "an audit file (kind = \"audit\")",
            "claims": "a claims file (kind = \"claims\")",
            "calibration": "a calibration study file (kind = \"calibration\")",
            "regimes": "a regime map (kind = \"regimes\")"}[kind]


def check_file_for(path: str | Path, command: str, *kinds: str) -> None:
    """Raise CliError when the TOML file ``path`` is not one of ``kinds``: what it is
    and which command takes it."""
    kind = toml_kind(path)
    if kind is None or kind in kinds:
        return
    raise CliError(f"{path}: this is {_what(kind)}, not for hexbridge {command}: use "
                   f"{COMMAND_OF[kind]} {path}")


def _folder_kind(d: Path) -> str | None:
    """None for a folder ``hexbridge report`` takes, else what the folder is."""
    if ((d / RUN_MARKER).is_file() and (d / RESOLVED_CONFIG).is_file()) or \
            (d / STUDY_TABLE).is_file() or (d / AUDIT_PLAN).is_file():
        return None
    if (d / RUN_MARKER).is_file():
        return (f"a run folder without its {RESOLVED_CONFIG} (the run did not get that far); "
                f"run it again with hexbridge run")
    if (d / NETWORK_META).is_file():
        return "a network folder (written by hexbridge netgen)"
    if (d / "report.html").is_file():
        return f"a report folder; report the folder it belongs to: hexbridge report {d.parent}"
    if (d / STUDY_RESOLVED).is_file():
        return f"a study folder without its {STUDY_TABLE} (the study did not start its runs)"
    try:
        runs = [c for c in d.iterdir() if (c / RUN_MARKER).is_file()]
    except OSError:
        runs = []
    if runs:
        return (f"a folder of run folders; report one of them (hexbridge report {runs[0]}) "
                f"or the study folder it belongs to")
    return (f"a folder that holds no hexbridge run, study or audit (no {RUN_MARKER}, "
            f"{STUDY_TABLE})")


def check_report_dirs(dirs: list[str]) -> None:
    """Raise CliError for the first argument of ``hexbridge report`` that is not a run,
    study or audit folder: it does not exist, is a file (which one), or what it is."""
    for text in dirs:
        d = Path(text)
        if not d.exists():
            raise CliError(f"{d}: no such folder (hexbridge report takes a run, study or "
                           f"audit folder)")
        if d.is_file():
            kind = toml_kind(d) if d.suffix == ".toml" else None
            if kind is not None:
                raise CliError(f"{d}: this is {_what(kind)}, not a folder: run it with "
                               f"{COMMAND_OF[kind]} {d}, then report the folder it writes")
            raise CliError(f"{d}: a file, not a folder (hexbridge report takes a run, study "
                           f"or audit folder)")
        what = _folder_kind(d)
        if what is not None:
            raise CliError(f"{d}: not a run, study or audit folder: this is {what}")
