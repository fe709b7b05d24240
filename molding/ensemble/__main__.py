"""``python -m molding.ensemble``: see :mod:`molding.ensemble.robustness`."""

from molding.ensemble.robustness import main

raise SystemExit(main())
