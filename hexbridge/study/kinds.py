"""The study kinds that compile from a file of their own into a study of run
configurations, found by name: ``audit`` (:mod:`.audit`), ``claims`` (:mod:`.claims`),
``capacity`` (:mod:`.capacity`) and ``regimes`` (:mod:`.regimes`).

Each kind module registers its :class:`StudyKind` here when it is imported (the
package imports all of them), and :func:`hexbridge.study.spec.study_from_dict` looks
the file's ``kind`` up with :func:`study_kind`. The kind modules build on the study as
a folder holds it (:mod:`hexbridge.results.spec`) and never import :mod:`.spec`, so
every arrow goes one way: spec -> kinds <- kind modules -> results.spec. A comparison
or calibration study, and the resolved form of every kind (its run configurations, in
``study.resolved.toml``), is read by :func:`hexbridge.results.spec.parse_study`.

A new kind: its name in :data:`hexbridge.results.spec.STUDY_KINDS` (and the keys of its
resolved form), a module that registers its :class:`StudyKind`, and that module
imported by ``hexbridge/study/__init__.py``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..results.spec import STUDY_KINDS, Study


@dataclass(frozen=True)
class StudyKind:
    """A kind of study file that compiles into a study: its ``name`` (the file's
    ``kind``), ``compiles(data)`` (whether a parsed file is this kind's own form, not its
    resolved form) and ``from_dict(data, folder=, default_name=, source=)`` (the
    compiler; every error a one-line ConfigError naming the key)."""

    name: str
    compiles: Callable[[Mapping[str, Any]], bool]
    from_dict: Callable[..., Study]


_KINDS: dict[str, StudyKind] = {}


def register(kind: StudyKind) -> StudyKind:
    """Add ``kind`` to the registry (a kind module calls this once, at import)."""
    if kind.name not in STUDY_KINDS:  # a study folder of that kind could not be read back
        raise ValueError(f"study kind {kind.name!r}: not in STUDY_KINDS "
                         f"({', '.join(STUDY_KINDS)})")
    if kind.name in _KINDS and _KINDS[kind.name] != kind:
        raise ValueError(f"study kind {kind.name!r} is registered twice")
    _KINDS[kind.name] = kind
    return kind


def study_kind(name: str) -> StudyKind | None:
    """The registered kind of that name, or None (comparison, calibration: no compiler)."""
    return _KINDS.get(name)


def kind_names() -> tuple[str, ...]:
    """The registered kinds, in the order they registered."""
    return tuple(_KINDS)
