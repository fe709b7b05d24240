"""Virtual injection molding machine: a nonlinear lumped physical model.

This is the *press*, not the controller's model: it imports no algorithm of
the package. It replaces the real machine of the paper (Fig 1) so that every
experiment can be replayed.

Physics (internal units: volume cm^3, pressure MPa, time s, mass g, °C)
-----------------------------------------------------------------------
* **Supply: pump, line and servo-valve** (SSV): spool position ``x_v``
  follows the command ``u/100`` with a first-order lag
  ``valve_time_constant``; oil flow by the orifice law
  ``Q_v = C sqrt(p_s - p_h)`` (regularised, laminar, below
  ``orifice_transition``) from the relief setting ``p_s``, where the valve's
  ``C_v x_v`` is in series with the fixed restriction of the supply line
  and injection-speed throttle, ``1/C^2 = 1/(C_v x_v)^2 + 1/C_line^2``, and
  the flow is limited to the pump's delivery ``Q_pump`` (a fixed pump with a
  relief valve holds ``p_s`` only while the valve takes less than the pump
  gives; smooth minimum, ``molding.press.kernel.valve_flow``). So the filling rate
  rises with the opening at small openings and saturates at large ones, as
  on a real machine whose injection speed is limited by its pump.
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

Integration (``integrator``): by default TR-BDF2 (trapezoidal rule then
BDF2; L-stable, second order) with error-controlled steps no longer than
``substep`` and a local error below ``tolerance`` on ``p_h`` and ``p``, each
stage solved by Newton's method on the stiff compressible pair in mass
coordinates, with the valve spool exact at the stage times and the phase
events (melt at the gate sensor, switch-over, gate freeze-off) located inside
the step. The first-order linearly implicit Euler at fixed substeps ``h = dt /
ceil(dt / substep)``, the press before TR-BDF2, stays as ``integrator="euler"``
(the reference of :mod:`molding.studies.accuracy`). A zero-order hold on ``u`` over
each sampling interval; after gate freeze-off, when the cavity is sealed and
its pressure analytic, one exponential step per interval. Melt masses are
states updated by the same transfers they leave, so melt mass is conserved to
rounding.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from molding.press import kernel as K
from molding.utils import validation as v
from molding.utils.paths import DATA, atomic_write_text, read_cached

__all__ = [
    "MachineParams",
    "MachineState",
    "InjectionMoldingMachine",
    "CycleRecord",
    "load_machine_params",
    "admissible_presses",
    "saved_presses",
    "run_cycle",
    "CYCLE_TIMES",
    "INTEGRATORS",
    "STRUCTURES",
    "VARIANT_FIELDS",
    "structures_markdown",
    "TYPICAL",
    "typical_range",
    "parameter_table_markdown",
]

#: Cycle timing of Tables 1-3 (s).
CYCLE_TIMES = {"injection": 13.0, "decompression": 2.0, "cooling": 10.0, "open": 10.0}
CYCLE_SECONDS = sum(CYCLE_TIMES.values())

PHASES = ("runner", "filling", "packing", "holding")
#: Press integrators, in the order of the kernel's codes (``molding.press.kernel.TRBDF2``, ``EULER``).
INTEGRATORS = ("trbdf2", "euler")
#: The press's structural variants, ``{field: choices}`` with the reference structure's
#: choice first (:data:`molding.press.kernel.STRUCTURES`).
STRUCTURES = K.STRUCTURES


#: Typical range of each physical parameter for a small reciprocating-screw
#: press (20-100 t clamp, 20-40 mm screw) molding polystyrene, with the source
#: or argument: ``{name: (low, high, source)}`` in the field's unit. Target 7
#: of :mod:`molding.calibration`: a parameter outside its range is a failed
#: target, and the calibration's search bounds are these ranges. The
#: numerical settings (``substep``, ``tolerance``, ``integrator``) have none.
TYPICAL = {
    "supply_pressure": (4.0, 21.0, "relief setting; injection hydraulics run at 14-21 MPa at most, "
                        "set lower for a part that needs 20-30 MPa of melt"),
    "pump_flow": (50.0, 1000.0, "pump delivery 3-60 L/min: 20-60 L/min on 20-100 t presses, "
                  "less on laboratory presses or at a reduced speed setting"),
    "line_conductance": (10.0, 3000.0, "supply line with the injection-speed throttle in series: "
                         "open, 0.2-0.5 MPa loss at 30 L/min (700-1100); throttled, "
                         "~1 L/min at 3 MPa (10)"),
    "area_ratio": (4.0, 15.0, "intensification A_h/A_n: 8-12 on standard units (140-200 MPa of "
                   "melt from 14-17 MPa), down to 4 on large-screw low-pressure units"),
    "screw_area": (2.0, 12.6, "16-40 mm screws of small presses"),
    "valve_flow_coefficient": (30.0, 630.0, "servo-valves rated 5-100 L/min at 7 MPa drop "
                               "(C_v = Q / sqrt(7 MPa))"),
    "valve_time_constant": (0.002, 0.03, "servo/proportional valves of 5-80 Hz bandwidth"),
    "orifice_transition": (0.01, 0.2, "laminar regularisation of the orifice law (numerical, small)"),
    "leakage_conductance": (0.1, 10.0, "servo-valve internal leakage 0.3-2 L/min at 7-21 MPa plus "
                            "cylinder seals and a bleed-off"),
    "oil_volume": (200.0, 1500.0, "injection cylinder (28 cm^2 x 10-20 cm) plus lines and hoses"),
    "oil_bulk_modulus": (500.0, 1600.0, "mineral oil 1400-1700 MPa; effective value lowered by hose "
                         "compliance and entrained air"),
    "barrel_melt_volume": (25.0, 45.0, "shot (22 cm^3 of runner and cavity) plus a 3-20 cm^3 cushion"),
    "melt_density": (0.93, 1.0, "PS melt at 200-250 degC (Tait data)"),
    "melt_bulk_modulus": (800.0, 2000.0, "PS melt at 200-250 degC, 0-50 MPa (Tait data)"),
    "check_ring_conductance": (0.0, 0.2, "worn to new check rings (back-flow of a few % of the shot)"),
    "runner_volume": (1.0, 5.0, "sprue and runner of a single-cavity 20 cm^3 mould"),
    "cavity_length": (10.1, 10.1, "paper"),
    "cavity_width": (6.5, 6.5, "paper"),
    "cavity_thickness": (0.3, 0.3, "paper"),
    "delivery_resistance": (5.0, 2000.0, "8 eta0 L/(pi r^4) of a 3-5 mm, 5-15 cm nozzle, sprue and "
                            "runner plus the gate, eta0 = 2-20 kPa s (PS, 220 degC)"),
    "delivery_stress": (0.2, 10.0, "2 tau* L/r with tau* = 10-50 kPa (PS) over the delivery path"),
    "gate_share": (0.1, 0.7, "the gate's share of the delivery resistance"),
    "runner_front_resistance": (0.01, 100.0, "front flow through the runner (short, wide channel)"),
    "cavity_front_resistance": (1.0, 20.0, "12 eta0 L/(W h^3) of the 101 x 65 x 3 mm cavity, "
                                "eta0 = 2-20 kPa s"),
    "front_stress": (0.3, 5.0, "2 tau* L/h with tau* = 10-50 kPa over the cavity"),
    "power_law_index": (0.2, 0.4, "PS at 10^2-10^4 1/s"),
    "melt_temperature": (200.0, 250.0, "PS processing window"),
    "glass_transition": (95.0, 105.0, "PS"),
    "wlf_c1": (17.44, 17.44, "universal WLF constant"),
    "wlf_c2": (51.6, 51.6, "universal WLF constant"),
    "no_flow_temperature": (100.0, 130.0, "PS, a little above T_g"),
    "gate_thickness": (0.05, 0.3, "gate gap 0.5-3 mm for a 3 mm wall"),
    "gate_skin_rate": (1e-4, 1e-2, "skin growth delta^2 = 2 kappa t with kappa of the order of the "
                       "PS thermal diffusivity (1e-3 cm^2/s) times the undercooling"),
    "gate_skin_erosion": (0.01, 10.0, "frozen gate layer in equilibrium after 0.1-100 cm^3 of hot "
                          "throughput"),
    "cavity_skin_rate": (5e-5, 2e-3, "as the gate skin, on the cavity walls"),
    "cooling_time_constant": (1.0, 10.0, "pressure decay of a sealed 3 mm PS part"),
    "pressure_noise": (0.005, 0.2, "piezoelectric cavity transducer chain, 0.01-0.2 % of 100 MPa"),
    "nozzle_noise": (0.01, 0.5, "strain-gauge melt/hydraulic pressure transducer"),
    "quantisation": (0.001, 0.05, "12-16 bit ADC over 100 MPa"),
    "melt_temperature_sd": (0.2, 3.0, "cycle-to-cycle melt temperature scatter"),
    "melt_temperature_drift": (0.0, 5.0, "slow barrel/heater drift"),
    "drift_period": (10.0, 200.0, "heater and barrel thermal time scale in cycles"),
    "check_ring_sd": (0.0, 0.5, "cycle-to-cycle check-ring closing scatter"),
    "shot_size_sd": (0.002, 0.03, "metering repeatability 0.2-3 %"),
    "cross_wlf_a1": (20.0, 35.0, "assumption: a Cross-WLF A1 (natural log, A2 = 51.6 K, D2 = T_g) "
                     "that gives PS the 3-6 %/K viscosity sensitivity of 200-250 degC (its viscosity "
                     "halves over 12-20 K; the universal WLF constants give 7 %/K at 220 degC)"),
    "valve_frequency": (20.0, 150.0, "servo/proportional valves: the 90 degree phase lag of the data "
                        "sheets' frequency response at 20-150 Hz"),
    "valve_damping": (0.5, 1.0, "assumption: the damping of a second-order fit to a data sheet's "
                      "frequency response (its amplitude ratio peaks little or not at all)"),
    "valve_rate_limit": (20.0, 200.0, "data sheets' step response: 0-100 % of the stroke in 5-50 ms"),
}  # fmt: skip


def typical_range(name):
    """The typical range of a :class:`MachineParams` field (:data:`TYPICAL`).

    Parameters
    ----------
    name : str
        The field.

    Returns
    -------
    tuple of float or None
        ``(low, high)`` in the field's unit, None for the numerical settings.
    """
    if name not in TYPICAL:
        return None
    return TYPICAL[name][:2]


def parameter_table_markdown(params):
    """Markdown table of every parameter: value, unit, typical range (:data:`TYPICAL`), whether
    it lies inside, and the source.

    Parameters
    ----------
    params : MachineParams
        The press.

    Returns
    -------
    str
        The table (``results/machine_params.md``).
    """
    lines = [
        "| parameter | value | unit | typical range | inside | source or argument |",
        "|---|---|---|---|---|---|",
    ]
    unused = params.unused_fields()
    for name, unit in MachineParams.units().items():
        if name not in TYPICAL or name in unused:
            continue
        lo, hi, source = TYPICAL[name]
        x = getattr(params, name)
        lines.append(
            f"| {name} | {x:.4g} | {unit} | {lo:g} - {hi:g} | "
            f"{'yes' if lo <= x <= hi else '**no**'} | {source} |"
        )
    return "\n".join(lines) + "\n"


#: The parameters of each structural variant (:data:`molding.press.kernel.STRUCTURES`):
#: ``{(structure field, choice): fields}``, read by the press only with that choice.
VARIANT_FIELDS = {
    ("viscosity", "cross_wlf"): ("cross_wlf_a1",),
    ("valve", "second_order"): ("valve_frequency", "valve_damping", "valve_rate_limit"),
}
#: Fields a press file may leave out (it then has the reference structure's defaults): the
#: structure fields and the variants' parameters, which :meth:`MachineParams.to_json` writes
#: only for a press that uses them, so a press of the reference structure reads and writes
#: as it did before the variants existed.
OPTIONAL_FIELDS = (*K.STRUCTURES, *(f for names in VARIANT_FIELDS.values() for f in names))


def structures_markdown():
    """The structural variants of the press and their parameters (``results/structures.md``).

    Returns
    -------
    str
        Markdown: per structure field its choices (the reference first) and what each means;
        then per variant parameter its default, unit, typical range and source (:data:`TYPICAL`).
    """
    meta = {f.name: f for f in fields(MachineParams)}
    lines = ["| field | reference | variants | meaning |", "|---|---|---|---|"]
    for name, choices in K.STRUCTURES.items():
        lines.append(f"| {name} | {choices[0]} | {', '.join(choices[1:])} | "
                     f"{meta[name].metadata['doc']} |")  # fmt: skip
    lines += ["", "| variant | parameter | default | unit | typical range | source or argument |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for (name, choice), names in VARIANT_FIELDS.items():
        for f in names:
            lo, hi, src = TYPICAL[f]
            lines.append(f"| {name}={choice} | {f} | {meta[f].default:g} | "
                         f"{meta[f].metadata['unit']} | {lo:g} - {hi:g} | {src} |")  # fmt: skip
    return "\n".join(lines) + "\n"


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
    are fitted on the static experiment and the dynamic record length only
    (see ``data/machine_params.json`` for their values, bounds and
    provenance). Every physical field's typical range for a small
    reciprocating-screw press, with its source or argument, is in
    :data:`TYPICAL` (listed below); the calibration keeps every field inside.
    """

    supply_pressure: float = _p(7.0, "MPa", "hydraulic supply pressure p_s")
    area_ratio: float = _p(4.0, "1", "A_h/A_n, hydraulic to screw area ratio")
    screw_area: float = _p(7.07, "cm^2", "screw cross-section A_n (30 mm screw)")
    valve_flow_coefficient: float = _p(
        120.0, "cm^3/(s MPa^0.5)", "orifice coefficient C_v at 100 % (about 19 L/min at 7 MPa)"
    )
    pump_flow: float = _p(
        300.0, "cm^3/s", "largest oil flow the pump delivers Q_pump (injection-speed setting)"
    )
    line_conductance: float = _p(
        1000.0,
        "cm^3/(s MPa^0.5)",
        "orifice coefficient C_line of the supply line in series with the valve",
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
    substep: float = _p(0.02, "s", "largest integration step (fixed step of the 'euler' reference)")
    tolerance: float = _p(
        0.001, "MPa", "local error tolerance of a TR-BDF2 step on p_h and p (error control)"
    )
    viscosity: str = field(
        default="ellis",
        metadata={"unit": "", "doc": "the melt's viscosity law: 'ellis' (reference) or "
                  "'cross_wlf' (Cross shear thinning, Cross-WLF temperature shift)"},
    )  # fmt: skip
    fill: str = field(
        default="lumped",
        metadata={"unit": "", "doc": "the cavity fill: 'lumped' (reference: one front "
                  "resistance, the skin of the oldest melt) or 'flow_length' (the skin along "
                  "the flow length)"},
    )  # fmt: skip
    valve: str = field(
        default="first_order",
        metadata={"unit": "", "doc": "the servo-valve spool: 'first_order' (reference lag) or "
                  "'second_order' (second-order spool with a rate limit)"},
    )  # fmt: skip
    cross_wlf_a1: float = _p(25.0, "1", "Cross-WLF A1 (natural log; with viscosity='cross_wlf')")
    valve_frequency: float = _p(
        25.0, "Hz", "natural frequency of the spool (with valve='second_order')"
    )
    valve_damping: float = _p(0.7, "1", "damping ratio of the spool (with valve='second_order')")
    valve_rate_limit: float = _p(
        40.0, "1/s", "largest spool speed, full strokes per s (with valve='second_order')"
    )
    integrator: str = field(
        default="trbdf2",
        metadata={
            "unit": "",
            "doc": "'trbdf2' (second-order TR-BDF2, default) or 'euler' (first-order reference)",
        },
    )
    provenance: dict = field(default_factory=dict, metadata={"unit": "", "doc": "calibration log"})

    def __post_init__(self):
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")
        for name, choices in K.STRUCTURES.items():
            if getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {choices}, got {getattr(self, name)!r}")
        for f in fields(self):
            if f.name in ("provenance", "integrator", *K.STRUCTURES):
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

        Parameters
        ----------
        path : str or pathlib.Path, optional
            A file to write (atomically: temporary file then rename).

        Returns
        -------
        str
            The JSON text.
        """
        unused = self.unused_fields()
        data = {
            "parameters": {
                f.name: {
                    "value": getattr(self, f.name),
                    "unit": f.metadata["unit"],
                    "doc": f.metadata["doc"],
                }
                for f in fields(self)
                if f.name != "provenance" and f.name not in unused
            },
            "provenance": self.provenance,
        }
        text = json.dumps(data, indent=2, sort_keys=False) + "\n"
        if path is not None:
            atomic_write_text(path, text)
        return text

    @classmethod
    def from_json(cls, text_or_path):
        """Read the format of :meth:`to_json`.

        Parameters
        ----------
        text_or_path : str or pathlib.Path
            A JSON string or a file path.

        Returns
        -------
        MachineParams
            The parameters, validated, with their provenance.

        Raises
        ------
        ValueError
            On unknown or missing names, missing or wrong units, or bad values (the message names
            the parameter).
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
        missing = [name for name in units if name not in params and name not in OPTIONAL_FIELDS]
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
        """A copy with some fields changed (validated).

        Parameters
        ----------
        **changes
            ``field=value`` pairs.

        Returns
        -------
        MachineParams
            The new parameters.

        Raises
        ------
        ValueError
            If a new value is outside its field's range.
        """
        d = asdict(self)
        d.update(changes)
        return MachineParams(**d)

    @property
    def structure(self):
        """The press's structure: ``{field: choice}`` of :data:`molding.press.kernel.STRUCTURES`."""
        return {name: getattr(self, name) for name in K.STRUCTURES}

    @property
    def structure_name(self):
        """``"reference"``, or the press's variant choices joined by ``+`` (for instance
        ``"cross_wlf"`` or ``"flow_length+second_order"``)."""
        chosen = [c for name, c in self.structure.items() if c != K.STRUCTURES[name][0]]
        return "+".join(chosen) or "reference"

    def unused_fields(self):
        """The fields of :data:`OPTIONAL_FIELDS` this press does not use: a structure field at
        the reference's choice, a variant's parameters when that variant is not chosen
        (:data:`VARIANT_FIELDS`). :meth:`to_json` leaves them out.

        Returns
        -------
        set of str
            Field names.
        """
        used = set()
        for name, choice in self.structure.items():
            if choice != K.STRUCTURES[name][0]:
                used |= {name, *VARIANT_FIELDS.get((name, choice), ())}
        return set(OPTIONAL_FIELDS) - used

    @property
    def cavity_volume(self):
        """Cavity volume (cm^3)."""
        return self.cavity_length * self.cavity_width * self.cavity_thickness


def _field_docs(cls):
    """The numpydoc Parameters and Notes sections of ``cls``'s docstring, written from its
    fields' metadata and :data:`TYPICAL` (the one place each parameter is described)."""
    rows = []
    for f in fields(cls):
        kind = f.type if isinstance(f.type, str) else f.type.__name__
        unit = f.metadata["unit"]
        default = "{}" if f.name == "provenance" else repr(f.default)
        unit_text = f", {unit}" if unit not in ("", "1") else ""
        rows.append(
            f"    {f.name} : {kind}, default {default}\n        {f.metadata['doc']}{unit_text}.\n"
        )
    ranges = "".join(
        f"    * ``{name}``: {lo:g} - {hi:g} {cls.units()[name]} ({src})\n"
        for name, (lo, hi, src) in TYPICAL.items()
    )
    return (
        "\n    Parameters\n    ----------\n" + "".join(rows)
        + "\n    Notes\n    -----\n    Typical range of each parameter, with its source or argument:\n\n"
        + ranges
    )  # fmt: skip


MachineParams.__doc__ += _field_docs(MachineParams)


def load_machine_params(path=None):
    """Load the press parameters, by default the calibrated reference press.

    The reference press is ``data/machine_params.json``, which the package carries
    (:data:`molding.utils.paths.DATA`), so an installed package gets the calibrated press too.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        A file in the format of :meth:`MachineParams.to_json`.

    Returns
    -------
    MachineParams
        The parameters.

    Raises
    ------
    ValueError
        When the file is missing or not a valid press (the dataclass defaults are never
        returned in its place).
    """
    path = DATA / "machine_params.json" if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"machine parameters: no such file {path}")
    return copy.copy(read_cached(path, MachineParams.from_json))  # callers may edit theirs


@dataclass(frozen=True)
class MachineState:
    """True (noise-free) state at the end of the last interval.

    Parameters
    ----------
    p : float
        Gate cavity pressure (MPa).
    p_n : float
        Nozzle pressure (MPa).
    p_h : float
        Hydraulic pressure (MPa).
    fill : float
        Cavity fill fraction (0-1).
    phase : str
        ``"runner"``, ``"filling"``, ``"packing"`` or ``"holding"``.
    t : float
        Time since injection start (s).
    valve : float
        Spool position (%).
    melt_mass : float
        Total melt mass (g).
    cycle : int
        Cycle number.
    clock : float
        Machine time (s) since the start of cycle 0 (cycles of :data:`CYCLE_TIMES`).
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

    Attributes
    ----------
    last_nozzle : float
        The last reading of :meth:`measure_nozzle` (MPa; NaN before the first
        of the cycle): the second transducer a supervisor reads without
        drawing a new noise sample.

    Examples
    --------
    >>> m = InjectionMoldingMachine(dt=0.02, seed=0)
    >>> m.reset(cycle=0)
    >>> p = [m.step(30.0) for _ in range(100)]
    >>> m.phase in PHASES and m.state.fill > 0
    True
    """

    def __init__(self, params=None, dt=0.02, seed=0):
        self.dt = v.positive("dt", dt)
        self.params = load_machine_params() if params is None else params
        self.seed = v.nonneg_int("seed", seed)
        self._phase0 = (None, math.nan)
        self.reset(0)

    @property
    def params(self):
        """The :class:`MachineParams` (assigning new ones takes effect at the next step)."""
        return self._params

    @params.setter
    def params(self, params):
        if not isinstance(params, MachineParams):
            raise TypeError("params must be a MachineParams")
        self._params = params
        self._state = None
        self._prm = params_vector(params)
        self.n_sub = max(1, int(math.ceil(self.dt / params.substep - 1e-9)))
        self.method = INTEGRATORS.index(params.integrator)

    # -- cycle set-up ---------------------------------------------------------
    def cycle_variation(self, cycle):
        """The per-cycle draws, a function of ``(seed, cycle)`` only.

        Parameters
        ----------
        cycle : int
            Cycle number.

        Returns
        -------
        dict
            ``{"melt_temperature": degC, "check_ring": cm^3/(s MPa), "shot_size": cm^3}``.
        """
        pr = self.params
        # the three draws in one call (the same numbers as three scalar draws)
        z_temp, z_ring, z_shot = np.random.default_rng([self.seed, cycle, 0]).standard_normal(3)
        phase0 = self._drift_phase()
        drift = pr.melt_temperature_drift * math.sin(2 * math.pi * cycle / pr.drift_period + phase0)
        temp = pr.melt_temperature + drift + pr.melt_temperature_sd * float(z_temp)
        return {
            "melt_temperature": temp,
            "check_ring": pr.check_ring_conductance * math.exp(pr.check_ring_sd * float(z_ring)),
            "shot_size": pr.barrel_melt_volume * (1.0 + pr.shot_size_sd * float(z_shot)),
        }

    def _drift_phase(self):
        """The phase of the melt-temperature drift (rad), a function of the seed only."""
        if self._phase0[0] != self.seed:  # drawn once per seed, not once per cycle
            self._phase0 = (self.seed, 2 * math.pi * np.random.default_rng([self.seed]).random())
        return self._phase0[1]

    def reset(self, cycle=0):
        """Start injection of cycle ``cycle`` (valve closed, melt at the nozzle).

        Parameters
        ----------
        cycle : int, default 0
            Cycle number: the cycle's variation and transducer draws follow from it and the seed.
        """
        self.cycle = v.nonneg_int("cycle", cycle)
        self.variation = self.cycle_variation(self.cycle)
        self._noise = np.random.default_rng([self.seed, self.cycle, 1])
        self._s, self._c = initial_state(self.params, self.variation)
        self._state = None
        self.last_nozzle = math.nan  # no nozzle reading yet this cycle

    # -- properties -----------------------------------------------------------
    @property
    def phase(self):
        """'runner' (melt not yet at the sensor), 'filling', 'packing' or 'holding'."""
        return self.state.phase

    @property
    def melt_mass(self):
        """Total melt mass in barrel, runner, cavity and leaked back (g)."""
        return self.state.melt_mass

    @property
    def kernel_state(self):
        """The live arrays ``(s, c)`` of the press kernel (:mod:`molding.press.kernel`): the
        state vector and this cycle's constants, for a compiled loop that steps this press
        itself (they stay valid until the next :meth:`reset`)."""
        self._state = None  # the caller will move it
        return self._s, self._c

    @property
    def state(self):
        """The true state as a :class:`MachineState`."""
        if self._state is None:  # built once per interval (the loop reads it often)
            self._state = self._build_state()
        return self._state

    def _build_state(self):
        pr, s = self.params, self._s.tolist()
        fill = min(max((s[K.VF] - pr.runner_volume) / pr.cavity_volume, 0.0), 1.0)
        return MachineState(
            p=s[K.P],
            p_n=pr.area_ratio * s[K.PH],
            p_h=s[K.PH],
            fill=fill,
            phase=PHASES[int(s[K.PHASE])],
            t=s[K.T],
            valve=100.0 * s[K.XV],
            melt_mass=s[K.MB] + s[K.MC] + s[K.MRING],
            cycle=self.cycle,
            clock=self.cycle * CYCLE_SECONDS + s[K.T],
        )

    # -- stepping -------------------------------------------------------------
    def step(self, u):
        """Hold the opening ``u`` for one sampling interval.

        Parameters
        ----------
        u : float
            Valve opening (%), in [0, 100] (else ValueError).

        Returns
        -------
        float
            The measured cavity pressure at the end of the interval (MPa).
        """
        u = v.in_range("u", u, 0.0, 100.0)
        self._state = None
        K.step(self._s, self._c, self._prm, u, self.dt, self.n_sub, self.method)
        return self.measure()

    def measure(self):
        """A new reading of the gate cavity pressure: noise, quantisation, >= 0.

        Returns
        -------
        float
            The reading (MPa).
        """
        pr = self.params
        p = float(self._s[K.P]) if self._s[K.PHASE] != K.RUNNER else 0.0
        return K.sensor(p, pr.pressure_noise, pr.quantisation, self._noise.normal())

    def measure_nozzle(self):
        """A new reading of the nozzle pressure, also kept in ``last_nozzle``.

        Returns
        -------
        float
            The reading (MPa).
        """
        pr = self.params
        p_n = pr.area_ratio * float(self._s[K.PH])
        self.last_nozzle = K.sensor(p_n, pr.nozzle_noise, pr.quantisation, self._noise.normal())
        return self.last_nozzle


def params_vector(params):
    """The kernel's parameter vector (order of :data:`molding.press.kernel.FIELDS`; a
    structure field as the index of its choice in :data:`molding.press.kernel.STRUCTURES`)."""
    values = [
        K.STRUCTURES[name].index(getattr(params, name)) if name in K.STRUCTURES
        else getattr(params, name)
        for name in K.FIELDS
    ]  # fmt: skip
    return np.array(values, dtype=float)


def _wlf(params, temp):
    """The zero-shear viscosity's temperature factor at ``temp`` (degC), up to a constant:
    the WLF law ``10^(-C1 d / (C2 + d))`` with the universal constants, or with
    ``viscosity='cross_wlf'`` Cross-WLF's ``exp(-A1 d / (A2 + d))`` (A2 = ``wlf_c2``,
    D2 = T_g, no pressure shift D3); ``d = temp - T_g``."""
    d = temp - params.glass_transition
    if params.viscosity == "cross_wlf":
        return math.exp(-params.cross_wlf_a1 * d / (params.wlf_c2 + d))
    return 10.0 ** (-params.wlf_c1 * d / (params.wlf_c2 + d))


def initial_state(params, variation):
    """State and per-cycle constant vectors at injection start for one cycle's draws."""
    pr = params
    tm = variation["melt_temperature"]
    c = np.empty(K.N_CONST)
    # WLF shift of the zero-shear resistances relative to 220 °C
    c[K.AT] = _wlf(pr, tm) / _wlf(pr, 220.0)
    # skin growth scales with the undercooling drive (T_nf - T_wall) / (T_melt - T_nf)
    c[K.SKIN] = (220.0 - pr.no_flow_temperature) / max(tm - pr.no_flow_temperature, 1.0)
    c[K.CRING] = variation["check_ring"]
    rho, vf0 = pr.melt_density, 0.05 * pr.runner_volume
    s = np.zeros(K.N_STATE)
    s[K.VF] = vf0
    s[K.MC] = rho * vf0  # melt in runner/cavity (g)
    s[K.MB] = rho * variation["shot_size"]  # melt in front of the screw (g)
    s[K.SG] = 1e-8  # gate skin squared (cm^2)
    s[K.PHASE] = K.RUNNER
    s[K.TFREEZE] = s[K.PFREEZE] = math.nan
    return s, c


@dataclass
class CycleRecord:
    """Sampled record of one injection phase.

    Parameters
    ----------
    t : numpy.ndarray
        End of each interval (s), length N like every array.
    u : numpy.ndarray
        Valve opening applied over the interval (%).
    p : numpy.ndarray
        Measured cavity pressure (MPa).
    p_true : numpy.ndarray
        True cavity pressure (MPa).
    p_n : numpy.ndarray
        Measured nozzle pressure (MPa).
    p_h : numpy.ndarray
        True hydraulic pressure (MPa).
    fill : numpy.ndarray
        Cavity fill fraction (0-1).
    phase : numpy.ndarray of str
        Phase of each sample.
    dt : float
        Sampling interval (s).
    cycle : int
        Cycle number.
    seed : int
        Press seed.
    extra : dict, optional
        Anything else a reader of the record attaches (for instance the file it came from).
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
        """Boolean mask of the samples in the given phases.

        Parameters
        ----------
        *phases : str
            Phase names (``"runner"``, ``"filling"``, ``"packing"``, ``"holding"``).

        Returns
        -------
        numpy.ndarray of bool
            True where the sample's phase is one of ``phases``.
        """
        return np.isin(self.phase, phases)

    def to_csv(self, path, columns=None):
        """Write the arrays as CSV with unit-suffixed headers (atomic write).

        Parameters
        ----------
        path : str or pathlib.Path
            The file.
        columns : sequence of str, optional
            The names to write (default all of :attr:`COLUMNS`, in its order), for instance
            ``("t", "u", "p", "p_n", "phase")`` for what a real press records.
        """
        names = [name for name, _ in self.COLUMNS]
        wanted = names if columns is None else list(columns)
        unknown = sorted(set(wanted) - set(names))
        if unknown:
            raise ValueError(f"columns: unknown name(s) {unknown}; accepted {names}")
        cols = [(name, h) for name, h in self.COLUMNS if name in wanted]
        lines = [",".join(h for _, h in cols)]
        for i in range(len(self)):
            row = [getattr(self, name)[i] for name, _ in cols]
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


def admissible_presses(folder=None, structure=None):
    """The saved presses of the ensemble that its calibration judged admissible.

    Parameters
    ----------
    folder : str or pathlib.Path, optional
        A folder of press files (default the bundled ``data/presses``, written by
        ``make ensemble``).
    structure : str, optional
        Only the presses of this :attr:`MachineParams.structure_name` (for instance
        ``"reference"``); default every structure.

    Returns
    -------
    list of tuple
        ``(name, params)`` with ``name`` the file's stem, in name order, for every press whose
        ``provenance["admissible"]`` is set.
    """
    return [
        (name, press)
        for name, press in saved_presses(folder)
        if press.provenance.get("admissible") and structure in (None, press.structure_name)
    ]


def saved_presses(folder=None):
    """Every saved press of the ensemble, admissible or not.

    Parameters
    ----------
    folder : str or pathlib.Path, optional
        A folder of press files (default the bundled ``data/presses``).

    Returns
    -------
    list of tuple
        ``(name, params)`` with ``name`` the file's stem, in name order.
    """
    folder = DATA / "presses" if folder is None else Path(folder)
    return [(f.stem, MachineParams.from_json(f)) for f in sorted(folder.glob("*.json"))]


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
    if type(machine) is InjectionMoldingMachine and not callable(policy):
        return _run_compiled(machine, _policy_array(policy, n))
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


def _policy_array(policy, n):
    arr = np.asarray(policy, dtype=float)
    if arr.ndim == 0:
        return np.full(n, v.in_range("policy", float(arr), 0.0, 100.0))
    _policy_fn(arr, n)  # validates
    return np.ascontiguousarray(arr[:n])


def _run_compiled(machine, u):
    """:func:`run_cycle` for a fixed profile in one compiled call (same draws, same record)."""
    n, pr = len(u), machine.params
    # the first draw is the reading the callable path hands to the policy before interval 0
    draws = machine._noise.normal(size=2 * n + 1)[1:]
    out = np.empty((7, n))
    codes = np.empty(n, dtype=np.int64)
    machine._state = None
    K.open_loop(
        machine._s, machine._c, machine._prm, u, machine.dt, machine.n_sub, machine.method,
        draws, pr.pressure_noise, pr.nozzle_noise, pr.quantisation, out, codes,
    )  # fmt: skip
    names = ("t", "u", "p", "p_true", "p_n", "p_h", "fill")
    return CycleRecord(
        **dict(zip(names, out, strict=True)),
        phase=np.asarray(PHASES)[codes],
        dt=machine.dt,
        cycle=machine.cycle,
        seed=machine.seed,
    )
