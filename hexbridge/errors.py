"""The errors hexbridge raises for its users, in one engine-free module.

Each message is one line; for bad input it names the field. Every layer raises
the ones that concern it, and the CLI (or any caller) can catch them without
importing the layer that raises them: ``ConfigError`` (scenario and study files,
:mod:`hexbridge.model.config`), ``NetgenError`` (network generation,
:mod:`hexbridge.sumo.netgen`), ``SumoError`` (SUMO itself, :mod:`hexbridge.sumo`),
``RunError``, ``InvariantError`` and ``PolicyError`` (a run, :mod:`hexbridge.sim`; the checker of
:mod:`hexbridge.verify` raises ``InvariantError`` too), ``StudyError``,
``ReportError`` and ``CalibrationError``; ``FolderLocked`` (another process writes in
the folder) and ``OutputWriteError`` (a run's file could not be written).
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A scenario or study file is invalid; the message names the key."""


class NetgenError(RuntimeError):
    """Network generation failed; the message is one line meant for the user."""


class SumoError(RuntimeError):
    """SUMO could not start or failed while running; the message carries SUMO's own words."""


class RunError(RuntimeError):
    """The run could not go on (SUMO disagreed with the controller, or failed)."""


class InvariantError(RunError):
    """A model invariant broke (while running with check_invariants, or in the tables)."""


class StudyError(RuntimeError):
    """A study cannot run (scheduler, network, folder); the message is one line."""


class ReportError(RuntimeError):
    """A report cannot be made (not a study folder, unreadable tables); one line."""


class CalibrationError(RuntimeError):
    """A calibration cannot be made; the message is one line."""


class FolderLocked(RuntimeError):
    """Another process writes in this run or study folder (:mod:`hexbridge.outputs`);
    the message names the folder and that process."""


class PolicyError(RunError):
    """A traffic-following policy failed (cannot be imported, lacks ``kt``, has unknown
    params, returned a bad value, or raised); one line naming the policy, the method
    and, where there is one, the aircraft and the time."""


class OutputWriteError(RunError):
    """A file of the run could not be written (disk full, file too large, read-only);
    the message names the file and the errno."""


# what the command line reports as one line (exit status 2) instead of a traceback
USER_ERRORS = (ConfigError, NetgenError, SumoError, RunError, StudyError, ReportError,
               CalibrationError, FolderLocked)
