"""``python -m fleet.cli_main``: the ``fleet`` command without the console script."""

from fleet.cli import entry

if __name__ == "__main__":
    entry()
