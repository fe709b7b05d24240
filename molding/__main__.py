"""``python -m molding COMMAND``: the package's commands.

``identify RECORD.csv``
    a recorded open-loop cycle of your press, answered as the paper answers for its own
    (:mod:`molding.reporting.own_press`).
``benchmark --controller package.module:Factory``
    your controller on the evaluation presses beside the paper's STR
    (:mod:`molding.benchmark.runs`).

The calibration and the ensemble have their own: ``python -m molding.calibration``,
``python -m molding.ensemble``.
"""

from __future__ import annotations

import sys

COMMANDS = {"identify": "molding.reporting.own_press", "benchmark": "molding.benchmark.runs"}


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in COMMANDS:
        print(__doc__.strip(), file=sys.stderr if argv else sys.stdout)
        return 0 if not argv or argv[0] in ("-h", "--help") else 2
    import importlib

    return importlib.import_module(COMMANDS[argv[0]]).main(argv[1:])


if __name__ == "__main__":
    raise SystemExit(main())
