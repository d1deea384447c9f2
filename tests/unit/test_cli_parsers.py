"""Every command group's parser builds and answers --help (a clash of two options, as
`fleet demo --plain` had after a merge, breaks `make demo` before it starts)."""

from __future__ import annotations

import argparse

import pytest

from fleet import cli


@pytest.mark.parametrize("group", sorted(cli.GROUPS))
def test_every_group_builds_and_helps(group, capsys):
    parser = cli.build_parser([group])
    with pytest.raises(SystemExit) as done:
        parser.parse_args([group, "--help"])
    assert done.value.code == 0
    assert f"fleet {group}" in capsys.readouterr().out


def test_every_subcommand_of_every_group_helps(capsys):
    for group in sorted(cli.GROUPS):
        parser = cli.build_parser([group])
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        inner = sub.choices[group]
        subs = [a for a in inner._actions if isinstance(a, argparse._SubParsersAction)]
        for name in (subs[0].choices if subs else {}):
            with pytest.raises(SystemExit) as done:
                parser.parse_args([group, name, "--help"])
            assert done.value.code == 0, (group, name)
