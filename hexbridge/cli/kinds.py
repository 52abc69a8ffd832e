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
# the plans that say which kind of study a folder holds (claims first: a claims folder
# has an audit's plan too): = CLAIMS_PLAN, CAPACITY_PLAN of hexbridge.study
_STUDY_FOLDERS = (("claims.json", "a claims folder (written by hexbridge study of a claims "
                                  "file)"),
                  (AUDIT_PLAN, "an audit folder (written by hexbridge study of an audit file)"),
                  ("capacity.json", "a capacity study folder (written by hexbridge study)"))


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


def _study_folder_what(d: Path) -> str | None:
    """What a study folder is (a claims, audit, capacity, calibration or plain study
    folder), None for any other folder."""
    for plan, what in _STUDY_FOLDERS:
        if (d / plan).is_file():
            return what
    if not ((d / STUDY_TABLE).is_file() or (d / STUDY_RESOLVED).is_file()):
        return None
    kind = toml_kind(d / STUDY_RESOLVED)
    if kind == "calibration":
        return "a calibration study folder (written by hexbridge calibrate)"
    return "a study folder (written by hexbridge study)"


def _run_of(d: Path) -> Path | None:
    """The first run folder of a study folder (``runs/CONFIG-sSEED``), or None."""
    try:
        return next((c for c in sorted((d / "runs").iterdir()) if (c / RUN_MARKER).is_file()),
                    None)
    except OSError:
        return None


def check_run_dir(text: str, command: str) -> Path:
    """The run folder ``text`` for ``hexbridge export`` and ``replay``; CliError in one
    line naming what it is otherwise (missing, a scenario or study file, a study,
    claims, audit, network or report folder) and what the command takes."""
    d = Path(text)
    takes = f"hexbridge {command} takes a run folder, written by hexbridge run"
    if not d.exists():
        raise CliError(f"{d}: no such run folder ({takes})")
    if d.is_file():
        kind = toml_kind(d) if d.suffix == ".toml" else None
        if kind is not None:
            raise CliError(f"{d}: this is {_what(kind)}, not a run folder: run it with "
                           f"{COMMAND_OF[kind]} {d}, then give hexbridge {command} a run "
                           f"folder it writes")
        raise CliError(f"{d}: a file, not a run folder ({takes})")
    if (d / RUN_MARKER).is_file():
        return d
    what = _study_folder_what(d)
    if what is not None:
        run = _run_of(d)
        example = f", e.g. {run}" if run is not None else ""
        raise CliError(f"{d}: this is {what}, not a run folder: give hexbridge {command} one "
                       f"of its run folders{example}")
    if (d / NETWORK_META).is_file():
        raise CliError(f"{d}: this is a network folder (written by hexbridge netgen), not a "
                       f"run folder ({takes})")
    if (d / "report.html").is_file() and (d.parent / RUN_MARKER).is_file():
        raise CliError(f"{d}: this is the report folder of a run, not the run folder: give "
                       f"{d.parent}")
    raise CliError(f"{d}: not a run folder (no {RUN_MARKER}; {takes})")


def check_study_file(text: str, command: str) -> None:
    """CliError for a folder given where ``hexbridge study`` or ``calibrate`` takes a
    study file: what the folder is, and what to do with it."""
    d = Path(text)
    if not d.is_dir():
        return
    what = _study_folder_what(d)
    if what is not None:
        raise CliError(f"{d}: this is {what}, not a study file: hexbridge {command} takes a "
                       f"study file (TOML), and the same file again continues the study; "
                       f"report the folder with hexbridge report {d}")
    if (d / RUN_MARKER).is_file():
        raise CliError(f"{d}: this is a run folder, not a study file: hexbridge {command} "
                       f"takes a study file (TOML), e.g. scenarios/studies/discounting.toml")
    raise CliError(f"{d}: a folder, not a study file: hexbridge {command} takes a study file "
                   f"(TOML), e.g. scenarios/studies/discounting.toml")
