"""molding: replication of "Modelling and self-tuning pressure control in an injection
molding cavity" on a virtual injection molding machine.

The package is layered; a layer imports only the layers below it (``make lint`` checks this
with import-linter, contract in ``pyproject.toml``):

========================  ==================================================================
``molding.ensemble``      verdicts across an ensemble of presses, on Dask
``molding.reporting``     claims and verdicts, figures and result files, the explorer, README
``molding.calibration``   the press calibrated on the paper's static facts
``molding.studies``       tuning maps, Monte Carlo, faults and supervision, accuracy
``molding.experiments``   the paper's experiments; the closed loop and its compiled engines
``molding.algorithms``    models, RLS, STR, set-point, RST, filters, supervisor (no press)
``molding.press``         the virtual machine and its faults (no algorithm)
``molding.paper``         the paper's printed tables
``molding.utils``         paths, numba compilation, input validation
========================  ==================================================================

Every public name of the subpackages is importable from ``molding`` itself
(``from molding import RecursiveLeastSquares``), loaded on first use (PEP 562), so that
``import molding`` stays light. Three names that two subpackages share are exported under
distinct names: ``reevaluate_calibration`` (:func:`molding.calibration.reevaluate`),
``reevaluate_ensemble`` (:func:`molding.ensemble.reevaluate`) and ``run_ensemble``
(:func:`molding.ensemble.run`).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: The subpackages, lowest layer first.
SUBPACKAGES = (
    "utils", "paper", "algorithms", "press", "experiments", "studies", "calibration",
    "reporting", "ensemble",
)  # fmt: skip

#: Top-level names that differ from their subpackage's: name -> (subpackage, name there).
RENAMED = {
    "reevaluate_calibration": ("calibration", "reevaluate"),
    "reevaluate_ensemble": ("ensemble", "reevaluate"),
    "run_ensemble": ("ensemble", "run"),
}

#: Subpackage -> the names it exports here (its ``__all__``, renamed as :data:`RENAMED`);
#: ``tests/test_infrastructure.py`` checks that this table is its subpackages' ``__all__``.
EXPORTS = {
    "paper": (
        "table1",
        "table2",
        "table2_staircase",
        "table3",
        "table3_experiments",
        "table4",
        "constants",
        "constant",
    ),
    "algorithms": (
        "first_order_zoh",
        "first_order_zoh_as_printed",
        "cavity_pressure_tf",
        "discretize",
        "tf_to_arx",
        "simulate_arx",
        "RecursiveLeastSquares",
        "arx_regressor",
        "identify_arx",
        "ArxFit",
        "loss_vn",
        "fpe",
        "simulation_errors",
        "n_over_N_from_ratio",
        "B1_MIN",
        "pole_from_time_constant",
        "pole_placement_first_order",
        "solve_diophantine",
        "saturate",
        "SelfTuningRegulator",
        "filling_setpoint",
        "packing_setpoint",
        "slope_for_peak",
        "peak_for_slope",
        "cavity_setpoint",
        "rst_design",
        "pi_design",
        "RSTController",
        "closed_loop_tf",
        "loop_tf",
        "loop_analysis",
        "DigitalFilter",
        "butterworth",
        "first_order_filter",
        "DETECTORS",
        "RESPONSES",
        "MARGIN",
        "QUANTILE",
        "Thresholds",
        "MONITOR",
        "Supervisor",
        "thresholds_from_statistics",
    ),
    "press": (
        "MachineParams",
        "MachineState",
        "InjectionMoldingMachine",
        "CycleRecord",
        "load_machine_params",
        "run_cycle",
        "CYCLE_TIMES",
        "INTEGRATORS",
        "TYPICAL",
        "typical_range",
        "parameter_table_markdown",
        "Fault",
        "SensorDropout",
        "Spikes",
        "StuckSensor",
        "SensorDrift",
        "StuckValve",
        "RateLimitedValve",
        "PlantChange",
        "ConstantSetpoint",
        "FaultyMachine",
    ),
    "experiments": (
        "table3_settings",
        "T1",
        "CLOSED_LOOP_DURATION",
        "LoopSettings",
        "LOOP",
        "TABLE2_OPENINGS",
        "TEXT_OPENINGS",
        "square_wave",
        "dynamic_open_loop",
        "phase_start",
        "filling_slope",
        "peak_pressure",
        "smoothed_peak",
        "fit_packing_time_constant",
        "packing_fit",
        "EQ33_STATUS",
        "StaticResult",
        "static_open_loop",
        "static_metrics",
        "PeakSlopeFit",
        "fit_peak_slope",
        "ORDERS",
        "BURN_IN",
        "identification_rows",
        "summarize",
        "IDENT_KEYS",
        "identification_campaign",
        "ClosedLoopResult",
        "cycle_settings",
        "tracking_metrics",
        "default_theta0",
        "str_controller",
        "closed_loop_cycle",
        "closed_loop_campaign",
        "run_closed_loop_batch",
        "BatchResult",
        "METRICS",
        "progress_bar",
    ),
    "studies": (
        "SAMPLE",
        "OBSERVER_TIME_CONSTANT",
        "N_IDENT",
        "CYCLES_PER_OPENING",
        "N_CLOSED",
        "COMPARISON_ARMS",
        "PAIRED",
        "COMPARISON_METRICS",
        "identification_summary",
        "static_summary",
        "cp_runs",
        "cp_summary",
        "closed_loop_comparisons",
        "comparison_columns",
        "closed_loop_summary",
        "press_results",
        "rounded",
        "MAP_METRICS",
        "tuning_map",
        "recommended_region",
        "quality",
        "open_loop_campaign",
        "controller_campaign",
        "monte_carlo",
        "integral_designs",
        "simulate_arx_loop",
        "windup_runs",
        "filter_study",
        "SCENARIOS",
        "SAFEGUARDS",
        "FORMS",
        "make_faults",
        "fault_cycle",
        "scenario_span",
        "fault_table",
        "synthetic_rls",
        "closed_loop_safeguards",
        "TRAINING_FIRST_CYCLE",
        "RMS_BOUND",
        "supervisor",
        "train_thresholds",
        "supervision_table",
        "false_alarm_study",
        "alarm_records",
        "supervision_markdown",
        "integrator_configs",
        "integrator_accuracy",
        "accuracy_markdown",
        "write_accuracy",
        "TOLERANCES",
        "CONFIGS",
    ),
    "calibration": (
        "CALIBRATED",
        "REALISTIC_NOISE",
        "SEEDS",
        "TARGETS",
        "search_bounds",
        "seed_facts",
        "evaluate",
        "implausible_parameters",
        "parameters_at_bounds",
        "residuals",
        "excess",
        "calibrate",
        "reevaluate_calibration",
        "shortfalls",
        "requirements_met",
        "targets_markdown",
    ),
    "reporting": (
        "evaluate_claims",
        "claims_markdown",
        "errata_markdown",
        "ERRATA",
        "load_results",
        "forced_saturation",
        "forced_saturation_row",
        "claims_changes",
        "story_markdown",
        "why_markdown",
        "z_score",
        "DEFAULTS",
        "explore_cycle",
        "explore_figure",
        "show_cycle",
        "build_explorer",
    ),
    "ensemble": (
        "task_specs",
        "admissibility",
        "calibration_task",
        "reevaluate_press",
        "reevaluate_ensemble",
        "evaluation_task",
        "run_ensemble",
        "load_members",
        "member_claims",
        "paper_quantities",
        "claim_numbers",
        "verdict_table",
        "robustness_summary",
        "robust_column",
        "robustness_markdown",
        "saved_robustness",
        "parameter_spread",
    ),
}

_WHERE = {name: pkg for pkg, names in EXPORTS.items() for name in names}

__all__ = [*SUBPACKAGES, *_WHERE]


def __getattr__(name):
    if name in SUBPACKAGES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _WHERE:
        pkg, there = RENAMED.get(name, (_WHERE[name], name))
        value = getattr(importlib.import_module(f"{__name__}.{pkg}"), there)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *__all__})
