"""Shared fixtures: free loopback ports, a bounded wait helper, the repository root, and
`fleet`: real processes stopped at the end of a test, their logs printed when it failed."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.ports import free_port, free_ports  # noqa: F401  (re-exported for tests)
from tests.procs import Fleet
from tests.wait import wait_for  # noqa: F401  (re-exported for tests)

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture
def port() -> int:
    return free_port()


def is_root() -> bool:
    return os.geteuid() == 0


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


def _skipped(config) -> list:
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    return list(reporter.stats.get("skipped", [])) if reporter is not None else []


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    skipped = _skipped(config)
    if skipped and os.environ.get("FLEET_ALLOW_SKIPS") != "1":
        terminalreporter.write_line(
            f"FAILED: {len(skipped)} test(s) skipped; every layer must run "
            "(`python -m tests.deps` says what is missing; FLEET_ALLOW_SKIPS=1 allows a partial run)",
            red=True, bold=True)


def pytest_sessionfinish(session, exitstatus):
    if os.environ.get("FLEET_ALLOW_SKIPS") == "1":
        return
    if exitstatus == pytest.ExitCode.OK and _skipped(session.config):
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(autouse=True)
def _fleet_logging_restored():
    """A test that runs a `fleet` command in-process (``cli.main``) points the ``fleet`` logger at
    that test's captured stderr; put the logger back so later tests never write to it closed."""
    import logging

    root = logging.getLogger("fleet")
    saved = (list(root.handlers), root.level, root.propagate)
    yield
    root.handlers[:], root.level, root.propagate = saved[0], saved[1], saved[2]
