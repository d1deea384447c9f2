"""`fleet`'s exit codes (fleet/errors.py), which the systemd units' restart policy keys on."""

from __future__ import annotations

import pytest

from fleet import cli, errors


def run_with(monkeypatch, exc: BaseException) -> int:
    """`fleet vision fit-camera` whose command function raises ``exc``."""
    from fleet.vision import cli as vcli

    def boom(args):
        raise exc

    monkeypatch.setattr(vcli, "cmd_fit_camera", boom)
    return cli.main(["vision", "fit-camera", "table.csv"])


@pytest.mark.parametrize("exc, code", [
    (errors.ConfigError("$.uav", "the roster is empty"), errors.EXIT_CONFIG),
    (errors.LinkError("no peer daemon"), errors.EXIT_FAILED),
    (RuntimeError("a bug"), errors.EXIT_CRASH),
    (KeyboardInterrupt(), 130),
])
def test_exit_code_per_kind_of_failure(monkeypatch, capsys, exc, code):
    assert run_with(monkeypatch, exc) == code
    assert len({errors.EXIT_CONFIG, errors.EXIT_FAILED, errors.EXIT_CRASH, 0}) == 4


def test_unknown_flag_is_a_config_error(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["peer", "--no-such-flag"])
    assert e.value.code == errors.EXIT_CONFIG
