"""Gymnasium environments of the press: one cycle an episode.

:class:`CavityPressureEnv` (a ``gymnasium.Env``, id :data:`ENV_ID`) and its native vector
form :class:`CavityPressureVectorEnv` (a ``gymnasium.vector.VectorEnv``, the id's
``vector_entry_point``: all N presses in one compiled call per step) run the batch stepper
(:class:`~molding.testbed.stepper.PressBatch`), so an episode is the cycle every route of the
testbed runs.

* **Action**: the valve opening (%), a ``Box`` of shape ``(1,)`` within the task's
  ``[u_min, u_max]`` (Table 3). Ignored before take-over (the valve is held at ``u_start``);
  after it, an action outside the bounds is clipped and counted in ``info["clipped"]``. For a
  normalised ``[-1, 1]`` action use Gymnasium's own ``gymnasium.wrappers.RescaleAction(env,
  -1.0, 1.0)`` (no variant of our own).
* **Observation**: the contract's (:data:`~molding.testbed.contract.OBS_FIELDS`), float64,
  always finite and inside :func:`~molding.testbed.contract.observation_bounds`.
* **Reward** (``reward="tracking"``, the default): after the action of sample k, minus the
  squared error (MPa^2) of the *true* cavity pressure to the set-point at sample k + 1 when
  that sample is past take-over and filling, else 0: an episode's return is minus the number
  of closed-loop filling samples times the square of the true-pressure RMS error the fault
  and supervision tables score. ``reward="peak"``: 0 until the last step, then minus the
  squared difference (MPa^2) of the cycle's highest true cavity pressure and eq (34)'s
  ``p_pp``.
* **Episode end**: ``terminated`` after the task's samples (CP-2: 5 s, 250 samples);
  ``truncated`` never, except by a time-limit wrapper.
* **Seeds and cycles**: ``reset(seed=s)`` sets the press seed to ``s`` (the cycle-to-cycle
  variation and transducer noise, :class:`~molding.press.machine.InjectionMoldingMachine`)
  and starts at the cycle index ``options["cycle"]`` (default 0); every following reset
  without a seed (the vector form's autoreset too) runs the next cycle of the same press,
  so a controller that learns from cycle to cycle can run. Without any seed the press seed
  is the constructor's. The vector form's sub-environment ``i`` takes seed ``s + i`` from an
  integer seed (a list gives each its own), as ``SyncVectorEnv`` seeds its environments.
* **Options** of ``reset`` (and the constructor): ``press``, ``task``, ``scenario`` (a fault
  scenario of :data:`~molding.press.scenarios.SCENARIOS`), ``drawn`` (each cycle's fault onset
  and size drawn from its seed and cycle index within :data:`~molding.press.scenarios.DRAWN`'s
  ranges, so that a learner cannot learn a fault's time by heart), ``cycle``; by default the
  reference press, CP-2's task and no fault. ``reset``'s ``info`` is the contract's.

The id's version moves past ``-v0`` whenever the press data or the task definitions change
what an episode is: :func:`episode_inputs_sha256` hashes them, and a test fails until the
version and :data:`EPISODE_INPUTS` move on together.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from molding.press.machine import load_machine_params, saved_presses
from molding.press.scenarios import DRAWN, SCENARIOS
from molding.testbed import contract as C
from molding.testbed.contract import make_task, observation_bounds, press_identity, resolve_press
from molding.testbed.stepper import PressBatch

__all__ = [
    "CavityPressureEnv",
    "CavityPressureVectorEnv",
    "ENV_ID",
    "REWARDS",
    "episode_inputs_sha256",
]

#: The registered id.
ENV_ID = "molding/CavityPressure-v0"
#: :func:`episode_inputs_sha256` when :data:`ENV_ID`'s version was last set: a change of what
#: an episode is fails ``tests/test_testbed.py`` until the version moves on and this with it.
EPISODE_INPUTS = "8778dd621c73ffb4c89fbf9b6442798343fe736bc83624474d9ec44a52231013"
#: The rewards on offer.
REWARDS = ("tracking", "peak")
_OPTIONS = ("press", "task", "scenario", "cycle", "drawn")


def _check_options(options):
    unknown = set(options or {}) - set(_OPTIONS)
    if unknown:
        raise ValueError(f"options must be among {list(_OPTIONS)}, got {sorted(unknown)}")
    return dict(options or {})


def episode_inputs_sha256():
    """The content hash of what defines an episode of :data:`ENV_ID`.

    Returns
    -------
    str
        sha256 over the bundled presses' content hashes (the reference press and the saved
        ensemble, :func:`~molding.testbed.contract.press_identity`), the four Table 3 tasks
        (:func:`~molding.testbed.contract.make_task`), the fault scenarios' descriptions, the
        drawn scenarios' ranges and the observation's fields.
    """
    presses = {name: press_identity(p) for name, p in saved_presses()}
    presses["reference"] = press_identity(load_machine_params())
    tasks = {name: dataclasses.asdict(make_task(name)) for name in ("CP-1", "CP-2", "CP-3", "CP-4")}
    text = json.dumps({"presses": presses, "tasks": tasks, "obs": C.OBS_FIELDS,
                       "scenarios": {k: d for k, (d, _) in SCENARIOS.items()},
                       "drawn": DRAWN}, sort_keys=True)  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()


class _Episodes:
    """What both environments share: the configuration, the cycle counter, the spaces and the
    reward over a :class:`PressBatch`."""

    def _configure(self, press, task, scenario, reward, drawn):
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {list(REWARDS)}, got {reward!r}")
        self.reward_kind = reward
        self._drawn = bool(drawn)
        self._press = resolve_press(press) if not isinstance(press, list) else press
        self._task = make_task(task)
        self._scenario = scenario
        self._batch = None

    def _spaces(self):
        t = self._task
        low, high = observation_bounds(t)
        obs = spaces.Box(low, high, dtype=np.float64)
        act = spaces.Box(np.array([t.u_min]), np.array([t.u_max]), dtype=np.float64)
        return obs, act

    def _apply(self, options):
        """Apply ``reset``'s options; returns whether the batch must be rebuilt."""
        rebuild = self._batch is None
        if "press" in options:
            self._press, rebuild = resolve_press(options["press"]), True
        if "task" in options:
            self._task, rebuild = make_task(options["task"]), True
        if "scenario" in options:
            self._scenario, rebuild = options["scenario"], True
        if "drawn" in options:
            self._drawn, rebuild = bool(options["drawn"]), True
        return rebuild

    def _rewards(self, batch, peak):
        """The rewards of the step just taken (:mod:`molding.testbed.envs`)."""
        if self.reward_kind == "tracking":
            scored = batch.closed_loop & (batch.phase == C.FILLING)
            err = batch.p_true - batch.obs[:, C.R]
            return np.where(scored, -(err * err), 0.0)
        if batch.done:
            return -((peak - self._task.p_pp) ** 2)
        return np.zeros(batch.n)


class CavityPressureEnv(_Episodes, gym.Env):
    """One cycle of the press an episode (see :mod:`molding.testbed.envs`).

    Parameters
    ----------
    press : press, optional
        As :func:`~molding.testbed.contract.resolve_press` takes it (default the reference press).
    task : str or Task, default "CP-2"
        The task.
    scenario : str, default "none"
        Fault scenario.
    seed : int, default 0
        Press seed until ``reset`` is given one.
    reward : {"tracking", "peak"}, default "tracking"
        The reward.
    drawn : bool, default False
        Draw each cycle's fault onset and size (:func:`~molding.press.scenarios.draw_faults`).
    render_mode : None
        No rendering (plot a :class:`~molding.testbed.stepper.Rollout` instead).
    """

    metadata = {"render_modes": []}

    def __init__(self, press=None, task="CP-2", scenario="none", seed=0, reward="tracking",
                 drawn=False, render_mode=None):  # fmt: skip
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self._configure(press, task, scenario, reward, drawn)
        self._seed = int(seed)
        self._cycle = -1
        self.observation_space, self.action_space = self._spaces()

    def reset(self, *, seed=None, options=None):
        """Start an episode: the next cycle, or a new press seed's first (see the module).

        Parameters
        ----------
        seed : int, optional
            The press seed (then the cycle index restarts at ``options["cycle"]``, default 0).
        options : dict, optional
            ``press``, ``task``, ``scenario``, ``drawn``, ``cycle``.

        Returns
        -------
        tuple
            ``(obs, info)``: the observation and the contract's ``info``.
        """
        super().reset(seed=seed)
        options = _check_options(options)
        rebuild = self._apply(options)
        if rebuild:
            self.observation_space, self.action_space = self._spaces()
        if seed is not None:
            self._seed, self._cycle = int(seed), int(options.get("cycle", 0))
        elif "cycle" in options:
            self._cycle = int(options["cycle"])
        else:
            self._cycle += 1
        self._batch = PressBatch(self._press, self._seed, self._cycle, self._scenario, self._task,
                                 self._drawn)  # fmt: skip
        self._peak = self._batch.p_true.copy()
        return self._batch.obs[0].copy(), self._batch.info(0)

    def step(self, action):
        """Hold the action's opening for one sampling interval.

        Parameters
        ----------
        action : array_like
            The valve opening (%), shape ``(1,)``.

        Returns
        -------
        tuple
            ``(obs, reward, terminated, truncated, info)``; ``info["clipped"]`` whether the
            action was clipped to the bounds.
        """
        if self._batch is None or self._batch.done:
            raise ValueError("call reset() before step(): the episode has ended")
        b = self._batch
        u = C.check_output(self, action, None, b.k)
        before = int(b.clipped[0])
        b.step(np.array([u]))
        np.maximum(self._peak, b.p_true, out=self._peak)
        reward = float(self._rewards(b, self._peak)[0])
        return b.obs[0].copy(), reward, b.done, False, {"clipped": int(b.clipped[0]) > before}


class CavityPressureVectorEnv(_Episodes, VectorEnv):
    """N cycles of the press stepped in one compiled call (see :mod:`molding.testbed.envs`).

    Sub-environment ``i`` equals a :class:`CavityPressureEnv` with the same configuration
    and seed step by step, autoreset included (``tests/test_testbed.py``).

    Parameters
    ----------
    num_envs : int
        N.
    press : press or list of presses, optional
        One press for all, or one per sub-environment.
    task : str or Task, default "CP-2"
        The task (one for all).
    scenario : str or list of str, default "none"
        Fault scenario, one or one per sub-environment.
    seed : int, default 0
        Press seed ``seed + i`` of sub-environment ``i`` until ``reset`` is given seeds.
    reward : {"tracking", "peak"}, default "tracking"
        The reward.
    drawn : bool, default False
        Draw each cycle's fault onset and size (:func:`~molding.press.scenarios.draw_faults`).
    render_mode : None
        No rendering.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs=1, press=None, task="CP-2", scenario="none", seed=0,
                 reward="tracking", drawn=False, render_mode=None):  # fmt: skip
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (no rendering), got {render_mode!r}")
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)
        presses = [resolve_press(p) for p in press] if isinstance(press, list) else press
        self._configure(presses, task, scenario, reward, drawn)
        self._seeds = [int(seed) + i for i in range(self.num_envs)]
        self._cycles = np.full(self.num_envs, -1, np.int64)
        self._set_spaces()

    def _set_spaces(self):
        self.single_observation_space, self.single_action_space = self._spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed=None, options=None):
        """Start every sub-environment's episode (see the module for seeds and cycles).

        Parameters
        ----------
        seed : int or list of int, optional
            Seeds: ``seed + i`` for sub-environment ``i``, or one each.
        options : dict, optional
            ``press``, ``task``, ``scenario``, ``drawn``, ``cycle`` (for all).

        Returns
        -------
        tuple
            ``(obs, info)``: observations ``(N, N_OBS)`` and the batch form's ``info``.
        """
        options = _check_options(options)
        if self._apply(options):
            self._set_spaces()
        if seed is not None:
            seeds = [int(seed) + i for i in range(self.num_envs)] if np.isscalar(seed) else seed
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or {self.num_envs} ints, got {len(seeds)}")
            self._seeds = [int(s) for s in seeds]
            self._cycles[:] = int(options.get("cycle", 0))
        elif "cycle" in options:
            self._cycles[:] = int(options["cycle"])
        else:
            self._cycles += 1
        self._batch = PressBatch(self._press, self._seeds, self._cycles, self._scenario,
                                 self._task, self._drawn)  # fmt: skip
        self._batch.prefetch(self._cycles + 1)  # the autoreset's cycles, prepared meanwhile
        self._peak = self._batch.p_true.copy()
        self._autoreset = False
        return self._batch.obs.copy(), self._batch.info()

    def step(self, actions):
        """One sampling interval of every sub-environment (NEXT_STEP autoreset: the step after
        an episode's end starts the next cycle, ignoring the actions, reward 0).

        Parameters
        ----------
        actions : array_like
            Openings (%), shape ``(N, 1)`` (or ``(N,)``).

        Returns
        -------
        tuple
            ``(obs, rewards, terminations, truncations, info)``; ``info["clipped"]`` per
            sub-environment.
        """
        if self._batch is None:
            raise ValueError("call reset() before step()")
        b, n = self._batch, self.num_envs
        if self._autoreset:  # every episode has the task's length: all end together
            self._cycles += 1
            b.reset(cycles=self._cycles)
            b.prefetch(self._cycles + 1)
            self._peak[:] = b.p_true
            self._autoreset = False
            zeros = np.zeros(n, bool)
            return b.obs.copy(), np.zeros(n), zeros, zeros.copy(), {"clipped": zeros.copy()}
        u = C.check_output(self, np.asarray(actions, float).reshape(-1), n, b.k)
        before = b.clipped.copy()
        b.step(u)
        np.maximum(self._peak, b.p_true, out=self._peak)
        rewards = self._rewards(b, self._peak)
        done = np.full(n, b.done)
        self._autoreset = b.done
        return b.obs.copy(), rewards, done, np.zeros(n, bool), {"clipped": b.clipped > before}


gym.register(
    id=ENV_ID,
    entry_point="molding.testbed.envs:CavityPressureEnv",
    vector_entry_point="molding.testbed.envs:CavityPressureVectorEnv",
)
