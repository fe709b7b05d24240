"""Virtual injection molding machine: a nonlinear lumped physical model.

This is the *press*, not the controller's model: it imports no algorithm of
the package. It replaces the real machine of the paper (Fig 1) so that every
experiment can be replayed.

Physics (internal units: volume cm^3, pressure MPa, time s, mass g, °C)
---------------------------------------------------------------------
* **Supply servo-valve** (SSV): spool position ``x_v`` follows the command
  ``u/100`` with a first-order lag ``valve_time_constant``; oil flow by the
  orifice law ``Q_v = C_v x_v sqrt(p_s - p_h)`` (regularised, laminar, below
  ``orifice_transition``) from the supply pressure ``p_s``.
* **Hydraulic cylinder and screw**: oil compressibility ``V_oil/beta_oil``,
  laminar leakage ``C_L p_h`` (cross-port and valve bypass), and a massless
  ram (paper's assumptions 1-2 with negligible friction): the force balance
  ``A_h p_h = A_n p_n`` gives the nozzle pressure ``p_n = r p_h`` with
  ``r = A_h/A_n``. The melt in front of the screw adds ``r^2 V_b/beta_melt``
  to the lumped capacitance, so ``p_h`` obeys a first-order-like balance
  (the intent of eq 1). Check-ring back-leakage ``C_ring p_n``.
* **Melt flow** nozzle -> runner -> gate -> cavity: an Ellis
  (generalised-Newtonian) law ``Q = (dp/R0)(1 + (|dp|/P*)^(1/n - 1))``
  (Newtonian at low stress, power law of index ``n`` at high stress) for the
  delivery path and for the advancing front. The front resistance grows in
  proportion to the filled length and with the frozen skin on the cavity
  walls; all zero-shear resistances scale with the WLF shift factor of
  polystyrene (very temperature sensitive near T_g). The gate skin
  ``delta_g`` grows by conduction and is eroded by the hot throughput,
  ``d(delta_g^2)/dt = 2 kappa_g - 2 e_g |Q| delta_g^2``; the gate freezes
  when the skin closes it.
* **Cavity node** (runner + filled cavity) with melt compressibility:
  ``m = rho0 V_f (1 + p/beta_melt)`` (eqs 3-6; the capacitance
  ``V_f/beta_melt`` and so ``c`` vary with time). The whole filled volume is
  taken at the gate pressure (a lumped choice that keeps ``p`` continuous at
  switch-over). The front advances with the front flow; switch-over to
  packing when the cavity (101 x 65 x 3 mm) is full; packing until the gate
  freezes; then holding: the sealed part cools and its pressure decays with
  ``cooling_time_constant``.
* **Sensors**: gate cavity pressure (zero until the melt reaches the sensor)
  and nozzle pressure, with Gaussian noise and ADC quantisation.
* **Cycle**: injection 13 s, decompression 2 s, cooling 10 s, open 10 s
  (Tables 1-3). Per cycle, melt temperature (slow drift plus a random
  part), check-ring leakage and shot size vary; the draws depend only on
  ``(seed, cycle)``.

Integration: fixed substeps ``h = dt / substeps`` with a zero-order hold on
``u`` over each sampling interval (after gate freeze-off, when the cavity is
sealed and its pressure analytic, one exponential step per interval). The stiff pressure pair ``(p_h, p)`` is
advanced by a linearly implicit (Rosenbrock-Euler) step, L-stable for the
stiff compressibility; the valve and the skins use exact exponential
updates for frozen coefficients. Melt masses are states updated by the
same transfers they leave, so melt mass is conserved to rounding.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from . import _validation as v
from .paths import DATA, atomic_write_text

__all__ = [
    "MachineParams",
    "MachineState",
    "InjectionMoldingMachine",
    "CycleRecord",
    "load_machine_params",
    "run_cycle",
    "CYCLE_TIMES",
]

#: Cycle timing of Tables 1-3 (s).
CYCLE_TIMES = {"injection": 13.0, "decompression": 2.0, "cooling": 10.0, "open": 10.0}

PHASES = ("runner", "filling", "packing", "holding")


def _p(default, unit, doc, low=0.0, high=math.inf, low_open=True):
    return field(
        default=default,
        metadata={"unit": unit, "doc": doc, "low": low, "high": high, "low_open": low_open},
    )


@dataclass
class MachineParams:
    """Physical parameters of the virtual press (units in each field's metadata).

    Sources: geometry of the cavity from the paper; hydraulic and polystyrene
    properties are typical handbook values (oil bulk modulus ~1.4 GPa; PS
    melt density ~0.95 g/cm^3, bulk modulus ~1 GPa at 220 °C, power-law
    index 0.25-0.35, T_g 100 °C with the universal WLF constants 17.44 and
    51.6 K); the fields listed in :data:`molding.calibration.CALIBRATED`
    are fitted on the static experiment only (see ``data/machine_params.json``
    for their values, bounds and provenance).
    """

    supply_pressure: float = _p(7.0, "MPa", "hydraulic supply pressure p_s")
    area_ratio: float = _p(4.0, "1", "A_h/A_n, hydraulic to screw area ratio")
    screw_area: float = _p(7.07, "cm^2", "screw cross-section A_n (30 mm screw)")
    valve_flow_coefficient: float = _p(
        120.0, "cm^3/(s MPa^0.5)", "orifice coefficient C_v at 100 % (about 19 L/min at 7 MPa)"
    )
    valve_time_constant: float = _p(0.01, "s", "servo-valve spool lag")
    orifice_transition: float = _p(0.05, "MPa", "pressure drop below which orifice flow is laminar")
    leakage_conductance: float = _p(
        1.0, "cm^3/(s MPa)", "laminar oil leakage C_L (calibrated)", low_open=False
    )
    oil_volume: float = _p(500.0, "cm^3", "oil volume of cylinder and lines")
    oil_bulk_modulus: float = _p(1400.0, "MPa", "oil bulk modulus")
    barrel_melt_volume: float = _p(35.0, "cm^3", "melt in front of the screw at injection start")
    melt_density: float = _p(0.95, "g/cm^3", "PS melt density at zero gauge pressure")
    melt_bulk_modulus: float = _p(1000.0, "MPa", "PS melt bulk modulus")
    check_ring_conductance: float = _p(
        0.02, "cm^3/(s MPa)", "check-ring back-leakage (nominal)", low_open=False
    )
    runner_volume: float = _p(2.0, "cm^3", "sprue + runner volume up to the gate sensor")
    cavity_length: float = _p(10.1, "cm", "cavity length (paper)")
    cavity_width: float = _p(6.5, "cm", "cavity width (paper)")
    cavity_thickness: float = _p(0.3, "cm", "cavity thickness (paper)")
    delivery_resistance: float = _p(
        0.4, "MPa s/cm^3", "zero-shear resistance nozzle+runner+gate at 220 °C (calibrated)"
    )
    delivery_stress: float = _p(0.5, "MPa", "Ellis transition pressure drop of the delivery path")
    gate_share: float = _p(0.3, "1", "share of the delivery resistance in the gate", high=1.0)
    runner_front_resistance: float = _p(
        0.2, "MPa s/cm^3", "zero-shear front resistance of the full runner"
    )
    cavity_front_resistance: float = _p(
        4.0, "MPa s/cm^3", "zero-shear front resistance of the full cavity at 220 °C (calibrated)"
    )
    front_stress: float = _p(
        1.0, "MPa", "Ellis transition pressure drop of the front flow (wall stress ~15 kPa)"
    )
    power_law_index: float = _p(0.3, "1", "power-law index n of PS", high=1.0)
    melt_temperature: float = _p(220.0, "degC", "nominal melt temperature at the nozzle")
    glass_transition: float = _p(100.0, "degC", "T_g of PS (WLF reference)")
    wlf_c1: float = _p(17.44, "1", "WLF C1 (universal)")
    wlf_c2: float = _p(51.6, "K", "WLF C2 (universal)")
    no_flow_temperature: float = _p(110.0, "degC", "no-flow temperature for skin growth")
    gate_thickness: float = _p(0.1, "cm", "gate gap")
    gate_skin_rate: float = _p(0.004, "cm^2/s", "gate skin growth kappa_g at 220 °C (calibrated)")
    gate_skin_erosion: float = _p(0.3, "1/cm^3", "gate skin erosion by throughput e_g")
    cavity_skin_rate: float = _p(2e-4, "cm^2/s", "cavity wall skin growth kappa_c")
    cooling_time_constant: float = _p(4.0, "s", "pressure decay of the sealed part")
    pressure_noise: float = _p(
        0.05, "MPa", "std of cavity transducer noise (calibrated on dynamic data)", low_open=False
    )
    nozzle_noise: float = _p(0.1, "MPa", "std of nozzle transducer noise", low_open=False)
    quantisation: float = _p(0.01, "MPa", "ADC step of both transducers", low_open=False)
    melt_temperature_sd: float = _p(0.8, "K", "cycle-to-cycle melt temperature std", low_open=False)
    melt_temperature_drift: float = _p(1.5, "K", "amplitude of the slow drift", low_open=False)
    drift_period: float = _p(40.0, "cycles", "period of the slow drift")
    check_ring_sd: float = _p(0.3, "1", "log-normal std of check-ring leakage", low_open=False)
    shot_size_sd: float = _p(0.01, "1", "relative std of the shot size", low_open=False)
    substep: float = _p(0.00025, "s", "integration substep (chosen by a convergence test)")
    provenance: dict = field(default_factory=dict, metadata={"unit": "", "doc": "calibration log"})

    def __post_init__(self):
        for f in fields(self):
            if f.name == "provenance":
                continue
            meta = f.metadata
            x = v.in_range(
                f.name, getattr(self, f.name), meta["low"], meta["high"], low_open=meta["low_open"]
            )
            setattr(self, f.name, x)
        if not isinstance(self.provenance, dict):
            raise TypeError("provenance must be a dict")

    @classmethod
    def units(cls):
        """``{field: unit}`` for every physical field."""
        return {f.name: f.metadata["unit"] for f in fields(cls) if f.name != "provenance"}

    def to_json(self, path=None):
        """Serialise as JSON ``{"parameters": {name: {"value", "unit", "doc"}}, "provenance"}``.

        Written atomically (temporary file then rename) when ``path`` is given.
        """
        data = {
            "parameters": {
                f.name: {
                    "value": getattr(self, f.name),
                    "unit": f.metadata["unit"],
                    "doc": f.metadata["doc"],
                }
                for f in fields(self)
                if f.name != "provenance"
            },
            "provenance": self.provenance,
        }
        text = json.dumps(data, indent=2, sort_keys=False) + "\n"
        if path is not None:
            atomic_write_text(path, text)
        return text

    @classmethod
    def from_json(cls, text_or_path):
        """Read the format of :meth:`to_json` (a JSON string or a file path).

        Raises
        ------
        ValueError
            On unknown or missing names, missing or wrong units, or bad values
            (the message names the parameter).
        """
        text = str(text_or_path)
        if not text.lstrip().startswith("{"):
            text = Path(text_or_path).read_text(encoding="utf-8")
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"machine parameters: not valid JSON ({exc})") from exc
        params = data.get("parameters") if isinstance(data, dict) else None
        if not isinstance(params, dict):
            raise ValueError("machine parameters: missing 'parameters' object")
        units = cls.units()
        missing = [name for name in units if name not in params]
        if missing:
            raise ValueError(f"machine parameters: missing parameter(s) {missing}")
        kwargs = {}
        for name, entry in params.items():
            if name not in units:
                raise ValueError(f"machine parameters: unknown parameter {name!r}")
            if not isinstance(entry, dict) or "value" not in entry:
                raise ValueError(f"machine parameters: {name!r} needs a 'value' and a 'unit'")
            if entry.get("unit") != units[name]:
                raise ValueError(
                    f"machine parameters: {name!r} must be in {units[name]!r}, "
                    f"got unit {entry.get('unit')!r}"
                )
            kwargs[name] = entry["value"]
        return cls(**kwargs, provenance=data.get("provenance", {}))

    def replace(self, **changes):
        """A copy with some fields changed (validated)."""
        d = asdict(self)
        d.update(changes)
        return MachineParams(**d)

    @property
    def cavity_volume(self):
        """Cavity volume (cm^3)."""
        return self.cavity_length * self.cavity_width * self.cavity_thickness


def load_machine_params(path=None):
    """Load :class:`MachineParams` from ``data/machine_params.json`` (or ``path``).

    Falls back to the dataclass defaults only when the default file does not
    exist yet (before the first calibration).
    """
    if path is None:
        path = DATA / "machine_params.json"
        if not path.exists():
            return MachineParams()
    return MachineParams.from_json(Path(path))


@dataclass(frozen=True)
class MachineState:
    """True (noise-free) state at the end of the last interval.

    Attributes: ``p`` gate cavity pressure (MPa), ``p_n`` nozzle pressure (MPa),
    ``p_h`` hydraulic pressure (MPa), ``fill`` cavity fill fraction (0-1),
    ``phase``, ``t`` time since injection start (s), ``valve`` spool
    position (%), ``melt_mass`` total melt mass (g), ``cycle``, and ``clock``
    the machine time (s) since the start of cycle 0 (cycles of
    :data:`CYCLE_TIMES`, 35 s each).
    """

    p: float
    p_n: float
    p_h: float
    fill: float
    phase: str
    t: float
    valve: float
    melt_mass: float
    cycle: int
    clock: float


class InjectionMoldingMachine:
    """The virtual press, sampled with a zero-order hold on the valve opening.

    Parameters
    ----------
    params : MachineParams, optional
        Default: :func:`load_machine_params`.
    dt : float, optional
        Sampling interval (s), > 0 (0.02 in Tables 1 and 3, 0.04 in Table 2).
    seed : int, optional
        Seed of the cycle-to-cycle variation and of the sensor noise.

    Examples
    --------
    >>> m = InjectionMoldingMachine(dt=0.02, seed=0)
    >>> m.reset(cycle=0)
    >>> p = [m.step(30.0) for _ in range(100)]
    >>> m.phase in PHASES and m.state.fill > 0
    True
    """

    def __init__(self, params=None, dt=0.02, seed=0):
        self.params = load_machine_params() if params is None else params
        if not isinstance(self.params, MachineParams):
            raise TypeError("params must be a MachineParams")
        self.dt = v.positive("dt", dt)
        self.seed = v.nonneg_int("seed", seed)
        self.n_sub = max(1, int(math.ceil(self.dt / self.params.substep - 1e-9)))
        self.reset(0)

    # -- cycle set-up ---------------------------------------------------------
    def cycle_variation(self, cycle):
        """The per-cycle draws, a function of ``(seed, cycle)`` only.

        Returns ``{"melt_temperature": °C, "check_ring": cm^3/(s MPa),
        "shot_size": cm^3}``.
        """
        pr = self.params
        rng = np.random.default_rng([self.seed, cycle, 0])
        phase0 = 2 * math.pi * np.random.default_rng([self.seed]).random()
        drift = pr.melt_temperature_drift * math.sin(2 * math.pi * cycle / pr.drift_period + phase0)
        return {
            "melt_temperature": pr.melt_temperature + drift + pr.melt_temperature_sd * rng.normal(),
            "check_ring": pr.check_ring_conductance * math.exp(pr.check_ring_sd * rng.normal()),
            "shot_size": pr.barrel_melt_volume * (1.0 + pr.shot_size_sd * rng.normal()),
        }

    def reset(self, cycle=0):
        """Start injection of cycle ``cycle`` (valve closed, melt at the nozzle)."""
        self.cycle = v.nonneg_int("cycle", cycle)
        pr = self.params
        var = self.cycle_variation(self.cycle)
        self.variation = var
        self._noise = np.random.default_rng([self.seed, self.cycle, 1])
        tm = var["melt_temperature"]
        # WLF shift of the zero-shear resistances relative to 220 °C
        self._a_t = self._wlf(tm) / self._wlf(220.0)
        # skin growth scales with the undercooling drive (T_nf - T_wall) / (T_melt - T_nf)
        self._skin = (220.0 - pr.no_flow_temperature) / max(tm - pr.no_flow_temperature, 1.0)
        self._c_ring = var["check_ring"]
        self._v_b0 = var["shot_size"]
        rho, vf0 = pr.melt_density, 0.05 * pr.runner_volume
        self._xv = 0.0
        self._ph = 0.0
        self._vf = vf0
        self._mc = rho * vf0  # melt in runner/cavity (g)
        self._mb = rho * self._v_b0  # melt in front of the screw (g)
        self._mring = 0.0  # melt leaked back past the check ring (g)
        self._p = 0.0
        self._sg = 1e-8  # gate skin squared (cm^2)
        self._t_cav = 0.0  # time the melt has been in the cavity (s)
        self._t = 0.0
        self._phase = "runner"
        self._t_freeze = math.nan
        self._p_freeze = math.nan

    def _wlf(self, temp):
        pr = self.params
        d = temp - pr.glass_transition
        return 10.0 ** (-pr.wlf_c1 * d / (pr.wlf_c2 + d))

    # -- properties -----------------------------------------------------------
    @property
    def phase(self):
        """'runner' (melt not yet at the sensor), 'filling', 'packing' or 'holding'."""
        return self._phase

    @property
    def melt_mass(self):
        """Total melt mass in barrel, runner, cavity and leaked back (g)."""
        return self._mb + self._mc + self._mring

    @property
    def state(self):
        """The true state as a :class:`MachineState`."""
        pr = self.params
        fill = min(max((self._vf - pr.runner_volume) / pr.cavity_volume, 0.0), 1.0)
        return MachineState(
            p=self._p,
            p_n=pr.area_ratio * self._ph,
            p_h=self._ph,
            fill=fill,
            phase=self._phase,
            t=self._t,
            valve=100.0 * self._xv,
            melt_mass=self.melt_mass,
            cycle=self.cycle,
            clock=self.cycle * sum(CYCLE_TIMES.values()) + self._t,
        )

    # -- flow laws ------------------------------------------------------------
    @staticmethod
    def _ellis(dp, r0, pstar, m):
        """Ellis law ``Q = dp/r0 (1 + (|dp|/P*)^m)`` and ``dQ/d(dp)`` (m = 1/n - 1)."""
        a = abs(dp) / pstar
        s = a**m
        q = dp / r0 * (1.0 + s)
        dq = (1.0 + (m + 1.0) * s) / r0
        return q, dq

    def _valve_flow(self, ph):
        pr = self.params
        d = pr.supply_pressure - ph
        c = pr.valve_flow_coefficient * self._xv
        d0 = pr.orifice_transition
        if d > d0:
            sq = math.sqrt(d)
            return c * sq, -c / (2.0 * sq)
        # laminar near zero drop (continuous value and slope at d0 up to a factor)
        k = c / math.sqrt(d0)
        return k * d, -k

    # -- stepping -------------------------------------------------------------
    def step(self, u):
        """Hold the opening ``u`` (%) for one interval; return the measured p (MPa)."""
        u = v.in_range("u", u, 0.0, 100.0)
        if self._phase == "holding":
            # sealed cavity: the cavity pressure is analytic and the hydraulic node is
            # advanced by one exponential step of the whole interval
            self._substep(u, self.dt)
            return self.measure()
        h = self.dt / self.n_sub
        for _ in range(self.n_sub):
            self._substep(u, h)
        return self.measure()

    def measure(self):
        """Measured gate cavity pressure (MPa): noise, quantisation, >= 0."""
        pr = self.params
        p = self._p if self._phase != "runner" else 0.0
        return self._sensor(p, pr.pressure_noise)

    def measure_nozzle(self):
        """Measured nozzle pressure (MPa)."""
        return self._sensor(self.params.area_ratio * self._ph, self.params.nozzle_noise)

    def _sensor(self, p, sd):
        q = self.params.quantisation
        y = p + sd * self._noise.normal()
        if q > 0:
            y = q * round(y / q)
        return max(y, 0.0)

    def _substep(self, u, h):
        pr = self.params
        r = pr.area_ratio
        # valve spool: exact first-order lag toward u/100
        self._xv = u / 100.0 + (self._xv - u / 100.0) * math.exp(-h / pr.valve_time_constant)
        ph, p = self._ph, self._p
        beta = pr.melt_bulk_modulus
        m = 1.0 / pr.power_law_index - 1.0
        rho = pr.melt_density
        sealed = self._phase == "holding"
        # lumped capacitance of the hydraulic node, in p_h units (cm^3/MPa)
        v_b = self._mb / (rho * (1.0 + r * ph / beta))
        c_h = pr.oil_volume / pr.oil_bulk_modulus + r * r * v_b / beta
        qv, dqv = self._valve_flow(ph)
        c_leak = pr.leakage_conductance + r * r * self._c_ring
        f1 = qv - c_leak * ph
        j11 = dqv - c_leak
        if sealed:
            # gate frozen: only the hydraulics move; exact step of the linearised node
            lam = j11 / c_h
            self._ph = ph + f1 / c_h * (math.expm1(lam * h) / lam if lam != 0 else h)
            self._ph = min(max(self._ph, 0.0), pr.supply_pressure)
            self._ring(h, self._ph)
            self._t += h
            self._p = self._p_freeze * math.exp(
                -(self._t - self._t_freeze) / pr.cooling_time_constant
            )
            return
        # delivery path nozzle -> gate with the gate skin
        hg = pr.gate_thickness
        delta_g = math.sqrt(self._sg)
        open_frac = max(1.0 - 2.0 * delta_g / hg, 1e-3)
        r_in = (
            pr.delivery_resistance
            * self._a_t
            * (1.0 - pr.gate_share + pr.gate_share / open_frac**3)
        )
        qi, dqi = self._ellis(r * ph - p, r_in, pr.delivery_stress, m)
        # advancing front
        full_volume = pr.runner_volume + pr.cavity_volume
        filling = self._vf < full_volume
        if filling:
            vr = pr.runner_volume
            skin = math.sqrt(2.0 * pr.cavity_skin_rate * self._skin * self._t_cav)
            gap = max(1.0 - 2.0 * skin / pr.cavity_thickness, 0.05)
            r_front = self._a_t * (
                pr.runner_front_resistance * min(self._vf, vr) / vr
                + pr.cavity_front_resistance * max(self._vf - vr, 0.0) / pr.cavity_volume / gap**3
            )
            qf, dqf = self._ellis(p, max(r_front, 1e-6), pr.front_stress, m)
            qf, dqf = max(qf, 0.0), dqf if qf > 0 else 0.0
        else:
            qf = dqf = 0.0
        c_n = self._vf / beta
        g = 1.0 + p / beta
        # linearly implicit Euler on (p_h, p)
        f1 -= r * qi
        j11 -= r * r * dqi
        j12 = r * dqi
        f2 = qi - qf * g
        j21 = r * dqi
        j22 = -dqi - dqf * g - qf / beta
        a11 = c_h - h * j11
        a12 = -h * j12
        a21 = -h * j21
        a22 = c_n - h * j22
        det = a11 * a22 - a12 * a21
        d1 = h * (f1 * a22 - a12 * f2) / det
        d2 = h * (a11 * f2 - a21 * f1) / det
        ph_new = min(max(ph + d1, 0.0), pr.supply_pressure)
        # the linearised fluxes of the same step move mass and volume
        qi = qi + dqi * (r * d1 - d2)
        dm = min(rho * qi * h, self._mb)  # cannot deliver more melt than the barrel holds
        dm = max(dm, -self._mc)
        self._mb -= dm
        self._mc += dm
        if filling:
            qf_new = max(qf + dqf * d2, 0.0)
            self._vf = min(self._vf + qf_new * h, full_volume, self._mc / rho)
        self._ring(h, ph_new)
        self._ph = ph_new
        # pressure from the equation of state of the node (mass-consistent)
        self._p = max(beta * (self._mc / (rho * self._vf) - 1.0), 0.0)
        # skins
        if self._vf > pr.runner_volume:
            self._t_cav += h
            kap = pr.gate_skin_rate * self._skin
            rate = 2.0 * pr.gate_skin_erosion * abs(qi)
            if rate > 1e-12:
                s_eq = 2.0 * kap / rate
                self._sg = s_eq + (self._sg - s_eq) * math.exp(-rate * h)
            else:
                self._sg += 2.0 * kap * h
        self._t += h
        self._update_phase()

    def _ring(self, h, ph):
        """Check-ring back-leakage: move melt from the screw chamber back (g)."""
        pr = self.params
        dm = min(pr.melt_density * self._c_ring * pr.area_ratio * ph * h, self._mb)
        self._mb -= dm
        self._mring += dm

    def _update_phase(self):
        pr = self.params
        if self._phase == "runner" and self._vf >= pr.runner_volume:
            self._phase = "filling"
        if self._phase == "filling" and self._vf >= pr.runner_volume + pr.cavity_volume:
            self._phase = "packing"
        if self._phase == "packing" and 2.0 * math.sqrt(self._sg) >= 0.999 * pr.gate_thickness:
            self._phase = "holding"
            self._t_freeze = self._t
            self._p_freeze = self._p


@dataclass
class CycleRecord:
    """Sampled record of one injection phase.

    Arrays (length N): ``t`` (s, end of each interval), ``u`` (% applied over
    the interval), ``p`` (measured cavity pressure, MPa), ``p_true`` (MPa),
    ``p_n`` (measured nozzle pressure, MPa), ``p_h`` (true hydraulic
    pressure, MPa), ``fill`` (0-1), ``phase`` (str). Scalars: ``dt``,
    ``cycle``, ``seed``.
    """

    t: np.ndarray
    u: np.ndarray
    p: np.ndarray
    p_true: np.ndarray
    p_n: np.ndarray
    p_h: np.ndarray
    fill: np.ndarray
    phase: np.ndarray
    dt: float
    cycle: int
    seed: int
    extra: dict = field(default_factory=dict)

    COLUMNS = (
        ("t", "t_s"),
        ("u", "u_percent"),
        ("p", "p_MPa"),
        ("p_true", "p_true_MPa"),
        ("p_n", "p_n_MPa"),
        ("p_h", "p_h_MPa"),
        ("fill", "fill_fraction"),
        ("phase", "phase"),
    )

    def __len__(self):
        return len(self.t)

    def mask(self, *phases):
        """Boolean mask of the samples in the given phases."""
        return np.isin(self.phase, phases)

    def to_csv(self, path):
        """Write the arrays as CSV with unit-suffixed headers (atomic write)."""
        lines = [",".join(h for _, h in self.COLUMNS)]
        for i in range(len(self)):
            row = [getattr(self, name)[i] for name, _ in self.COLUMNS]
            lines.append(",".join(x if isinstance(x, str) else f"{x:.6g}" for x in row))
        atomic_write_text(path, "\n".join(lines) + "\n")


def _policy_fn(policy, n):
    if callable(policy):
        return policy
    arr = np.asarray(policy, dtype=float)
    if arr.ndim == 0:
        u0 = v.in_range("policy", float(arr), 0.0, 100.0)
        return lambda k, t, y: u0
    arr = v.finite_array("policy", arr)
    if len(arr) < n:
        raise ValueError(f"policy array must have at least {n} samples, got {len(arr)}")
    if arr.min() < 0 or arr.max() > 100:
        raise ValueError("policy openings must be in [0, 100] %")
    return lambda k, t, y: arr[k]


def run_cycle(machine, policy, duration=13.0):
    """Run ``duration`` seconds of injection from the machine's current state.

    Call ``machine.reset(cycle)`` first: this function does not reset.

    Parameters
    ----------
    machine : InjectionMoldingMachine
    policy : float, array_like or callable
        Fixed opening (%), an opening per sample, or ``policy(k, t, y) -> u``
        where ``y`` is the last measured cavity pressure (MPa) and ``t`` the
        time (s) at the start of interval ``k``.
    duration : float, optional
        Seconds (default the 13 s injection time of Tables 1-3).

    Returns
    -------
    CycleRecord
    """
    duration = v.positive("duration", duration)
    n = int(round(duration / machine.dt))
    fn = _policy_fn(policy, n)
    out = {k: np.empty(n) for k in ("t", "u", "p", "p_true", "p_n", "p_h", "fill")}
    phase = np.empty(n, dtype="<U8")
    y = machine.measure()
    t0 = machine.state.t
    for k in range(n):
        u = v.in_range("u", fn(k, t0 + k * machine.dt, y), 0.0, 100.0)
        y = machine.step(u)
        s = machine.state
        out["t"][k] = s.t
        out["u"][k] = u
        out["p"][k] = y
        out["p_true"][k] = s.p
        out["p_n"][k] = machine.measure_nozzle()
        out["p_h"][k] = s.p_h
        out["fill"][k] = s.fill
        phase[k] = s.phase
    return CycleRecord(**out, phase=phase, dt=machine.dt, cycle=machine.cycle, seed=machine.seed)
