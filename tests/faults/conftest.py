"""System-test fixtures: a `fleet` of real processes, stopped at the end, logs shown on failure."""

from __future__ import annotations

import pytest

from tests.procs import Fleet


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


@pytest.fixture
def fleet(tmp_path, request):
    f = Fleet(tmp_path)
    yield f
    f.stop_all()
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        print(f.dump_logs())
