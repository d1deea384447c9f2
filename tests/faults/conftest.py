"""Fault-test fixtures: a network lab per test (namespaces, bridge, nftables), always removed.

At session start any namespace a killed run left behind (prefix ``fltz``, owner gone) is
removed; each test's lab is closed by its fixture even when the test fails, and the test fails
if anything is left.
"""

from __future__ import annotations

import pytest

from tests.faults import netns


@pytest.fixture(scope="session", autouse=True)
def _clean_leftovers():
    if netns.available() is None:
        netns.clean_leftovers()
    yield
    if netns.available() is None:
        left = netns.clean_leftovers()
        assert not left, f"fault tests left namespaces behind: {left}"


@pytest.fixture
def netlab(request):
    """``netlab(n)`` -> an open :class:`netns.NetLab` of n drones, closed after the test."""
    why = netns.available()
    if why is not None:
        pytest.skip(f"fault tests: {why}")
    labs: list[netns.NetLab] = []

    def make(n: int) -> netns.NetLab:
        prefix = netns.lab_prefix(f"t{len(labs)}")
        lab = netns.NetLab(prefix, n).open()
        labs.append(lab)
        return lab

    yield make
    for lab in labs:
        lab.close()
