"""Griffe extension for the API reference: the docstrings' Sphinx roles
(``:func:`load_run```, ``:mod:`hexbridge.errors```) shown as code, as a reader of the
source sees them, instead of raw role markup."""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:mod|func|class|meth|attr|data|exc|obj):`~?([^`]+)`")


class SphinxRolesAsCode(griffe.Extension):
    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(r"`\1`", obj.docstring.value)
