"""Infrastructure every layer may use: the repository's folders (:mod:`~molding.utils.paths`),
the optional numba compilation (:mod:`~molding.utils.jit`) and the checks of bad input
(:mod:`~molding.utils.validation`). It imports no other part of molding.
"""

from __future__ import annotations
