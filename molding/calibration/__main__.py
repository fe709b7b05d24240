"""``python -m molding.calibration``: see :mod:`molding.calibration.search`."""

from molding.calibration.search import main

raise SystemExit(main())
