"""The press as a testbed for any controller.

One controller contract (:mod:`~molding.testbed.contract`: ``reset(info)``, ``step(obs) ->
u``, a batch form) and three ways onto the press: the compiled batch stepper
(:mod:`~molding.testbed.stepper`, :func:`run_controller`), the Gymnasium environments
(:mod:`~molding.testbed.envs`, registered as ``molding/CavityPressure-v0``) and python-control
systems (:mod:`~molding.testbed.iosys`). It composes the press (with its fault scenarios)
and the experiments' compiled sample; the paper's controllers meet the contract through
:class:`ControllerAdapter`, and their reference scores come from :mod:`~molding.testbed.reference`.

Gymnasium is an optional dependency (the wheel's extra ``gym``): importing this subpackage
registers the environment id when Gymnasium is installed; without it, asking for
:class:`CavityPressureEnv` raises an ImportError that names the extra.
"""

from __future__ import annotations

import importlib

from molding.testbed import contract, iosys, reference, stepper
from molding.testbed.contract import *  # noqa: F403
from molding.testbed.iosys import *  # noqa: F403
from molding.testbed.reference import *  # noqa: F403
from molding.testbed.stepper import *  # noqa: F403

#: The environments' names (in :mod:`molding.testbed.envs`, which imports Gymnasium).
ENVS = (
    "CavityPressureEnv",
    "CavityPressureVectorEnv",
    "ENV_ID",
    "REWARDS",
    "episode_inputs_sha256",
)

__all__ = [*contract.__all__, *stepper.__all__, *iosys.__all__, *reference.__all__, *ENVS]

try:  # register the id where Gymnasium is at hand
    importlib.import_module("molding.testbed.envs")
except ImportError as exc:  # pragma: no cover - gymnasium is pinned in requirements.txt
    if exc.name != "gymnasium":
        raise


def __getattr__(name):
    if name in ENVS:
        try:
            envs = importlib.import_module("molding.testbed.envs")
        except ImportError as exc:
            if exc.name == "gymnasium":
                raise ImportError(
                    f"molding.{name} needs Gymnasium: pip install 'molding[gym]' "
                    "(or gymnasium==1.4.0, as requirements.txt pins it)"
                ) from exc
            raise
        return getattr(envs, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
