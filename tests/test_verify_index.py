"""hexbridge.verify: the run index and its checks, each check on its own."""

import pytest

from hexbridge.errors import InvariantError
from hexbridge.verify.checks import check_continuity, check_decisions, check_optimal
from hexbridge.verify.invariants import CHECKS, index_run
from tests.test_cosim import HEAD_ON, TOL_S, runs  # noqa: F401  (the fixture)

pytestmark = pytest.mark.sumo


def test_every_check_passes_alone_in_any_order(runs):  # noqa: F811
    sc, _res, _f, tables = runs("headon", HEAD_ON)
    ix = index_run(tables, sc, sc.make_grid(), TOL_S)
    for check in reversed(CHECKS):
        check(ix)


def test_a_check_alone_raises_the_structural_error_of_what_it_reads(runs):  # noqa: F811
    sc, _res, _f, tables = runs("headon", HEAD_ON)
    t = {k: v.copy() for k, v in tables.items()}
    t["decisions"].loc[0, "q"] = 99  # a decision in a cell outside the grid
    ix = index_run(t, sc, sc.make_grid(), TOL_S)
    check_continuity(ix)  # reads no decision
    for check in (check_decisions, check_optimal):
        with pytest.raises(InvariantError, match=r"^decisions: .* cell is not in the grid$"):
            check(ix)
