"""``python -m rexfs`` and the ``rexfs`` console script (:func:`run`): the start-up guard
(:mod:`rexfs._entry`) before the command's modules load, then :func:`rexfs.cli.main`."""

import sys

from ._entry import guard


def run() -> int:
    guard()
    from .cli import main

    return main()


if __name__ == "__main__":
    sys.exit(run())
