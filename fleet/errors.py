"""One error root for the whole project; each package derives its own base from it.

Messages are built from fields so that tests can assert the text, for example
``ConfigError("roster[1].uav", "expected int >= 1, got 'x'")``.
"""

from __future__ import annotations

# Exit codes of every `fleet` command (deploy/systemd/ keys its restart policy on them):
EXIT_OK = 0
EXIT_CONFIG = 2  # a bad fleet file or command line (argparse's own code): restarting cannot help
EXIT_FAILED = 3  # a link or a device failed while running (LinkError and the rest): restart
EXIT_CRASH = 70  # an unexpected exception (a bug, a dead thread; sysexits' EX_SOFTWARE): restart


class FleetError(Exception):
    """Root of every error that fleet raises on purpose; ``exit_code`` is what `fleet` exits
    with when one reaches ``main`` (2 unless a subclass says otherwise)."""

    exit_code = EXIT_CONFIG


class ConfigError(FleetError):
    """A fleet file or a command-line value is wrong; names the path of the bad field."""

    def __init__(self, path: str, problem: str, source: str | None = None) -> None:
        self.path = path
        self.problem = problem
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}bad config at `{path}`: {problem}")


class DecodeError(FleetError):
    """A payload from the network could not be decoded; ``kind`` names the counter it goes to."""

    def __init__(self, kind: str, detail: str) -> None:
        self.kind = kind
        self.detail = detail
        super().__init__(f"{kind}: {detail}")


class LinkError(FleetError):
    """A local or fleet link is down or did not answer in time (a service manager restarts)."""

    exit_code = EXIT_FAILED
