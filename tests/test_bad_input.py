"""The bad-input catalogue: every public function and constructor rejects bad
input with a ValueError (TypeError for a wrong type) whose message names the
parameter and the accepted range. Grouped by class of bad input."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from molding import experiments as X
from molding.algorithms import controllers as C
from molding.algorithms import estimation as E
from molding.algorithms import models as MD
from molding.algorithms import setpoint as S
from molding.algorithms import supervision as SV
from molding.calibration import search as CA
from molding.ensemble import robustness as EN
from molding.paper import tables as PA
from molding.press import faults as F
from molding.press import machine as M
from molding.studies import reliability as RL

NAN, INF = float("nan"), float("inf")
GOOD_Y = np.linspace(0.0, 10.0, 50)
GOOD_U = np.linspace(10.0, 60.0, 50)


def str_(**kw):
    args = dict(forgetting=0.75, t1=0.7, u_min=0.5, u_max=90.0, theta0=[-0.9, 0.05])
    args.update(kw)
    return C.SelfTuningRegulator(**args)


# (class, id, call, exception, message regex naming the parameter and range)
# fmt: off
CATALOGUE = [
    # 1. NaN scalars
    ("nan", "zoh_tau", lambda: MD.first_order_zoh(1.0, NAN, 0.02), ValueError, "tau must be finite"),
    ("nan", "setpoint_slope", lambda: S.filling_setpoint(1.0, 0.0, NAN), ValueError, "slope"),
    ("nan", "str_step_r", lambda: str_().step(NAN, 1.0), ValueError, "r must be finite"),
    ("nan", "saturate_v", lambda: C.saturate(NAN, 0.5, 90.0), ValueError, "v must be finite"),
    ("nan", "machine_step_u", lambda: M.InjectionMoldingMachine(seed=0).step(NAN), ValueError, "u must be finite"),
    # 2. infinities
    ("inf", "fpe_vn", lambda: E.fpe(INF, 2, 100), ValueError, "vn must be finite"),
    ("inf", "peak_for_slope", lambda: S.peak_for_slope(INF), ValueError, "slope must be finite"),
    ("inf", "identify_y", lambda: E.identify_arx(np.r_[GOOD_Y[:-1], INF], GOOD_U, 1, 1), ValueError, "y must contain only finite"),
    ("inf", "drift_rate", lambda: F.SensorDrift(0.0, INF), ValueError, "rate must be finite"),
    # 3. wrong shapes and lengths
    ("shape", "identify_2d", lambda: E.identify_arx(np.ones((5, 5)), np.ones((5, 5)), 1, 1), ValueError, "y must be 1-D"),
    ("shape", "rls_phi", lambda: E.RecursiveLeastSquares(2).update([1.0, 2.0, 3.0], 1.0), ValueError, r"phi must have shape \(2,\)"),
    ("shape", "rls_theta0", lambda: E.RecursiveLeastSquares(2, theta0=[1.0]), ValueError, "theta0 must have length n_params=2"),
    ("shape", "rls_p0", lambda: E.RecursiveLeastSquares(2, p0=np.eye(3)), ValueError, r"p0 must be a scalar or an \(2, 2\) matrix"),
    ("shape", "lengths", lambda: E.identify_arx(GOOD_Y, GOOD_U[:-1], 1, 1), ValueError, "array lengths must match: y=50, u=49"),
    ("shape", "simulate_u", lambda: MD.simulate_arx([1.0, -0.9], [0.1], np.ones((3, 3))), ValueError, "u must be 1-D"),
    # 4. empty arrays
    ("empty", "loss_vn", lambda: E.loss_vn([]), ValueError, "errors must have at least 1"),
    ("empty", "identify", lambda: E.identify_arx([], [], 1, 1), ValueError, "y must have more than"),
    ("empty", "polynomial", lambda: C.solve_diophantine([], [0.1], [1.0, -0.7]), ValueError, "a must have at least 1"),
    ("empty", "fit_peak_slope", lambda: X.fit_peak_slope([], []), ValueError, "slope"),
    # 5. negative time constants and dt
    ("negative_time", "zoh_tau", lambda: MD.first_order_zoh(1.0, -0.05, 0.02), ValueError, "tau must be > 0"),
    ("negative_time", "pole_dt", lambda: C.pole_from_time_constant(0.04, -0.02), ValueError, "dt must be > 0"),
    ("negative_time", "packing_tau", lambda: S.packing_setpoint(0.1, 10.0, 20.0, -0.16), ValueError, "tau_p must be > 0"),
    ("negative_time", "machine_dt", lambda: M.InjectionMoldingMachine(dt=-0.02), ValueError, "dt must be > 0"),
    ("negative_time", "duration", lambda: X.dynamic_open_loop(duration=-1.0), ValueError, "duration must be > 0"),
    # 6. zero time constants and dt
    ("zero_time", "zoh_dt", lambda: MD.first_order_zoh(1.0, 0.05, 0.0), ValueError, "dt must be > 0"),
    ("zero_time", "pole_tau", lambda: C.pole_from_time_constant(0.0, 0.02), ValueError, "time_constant must be > 0"),
    ("zero_time", "discretize", lambda: MD.discretize(MD.cavity_pressure_tf(1.0, 0.1, 0.01), 0.0), ValueError, "dt must be > 0"),
    ("zero_time", "params_substep", lambda: M.MachineParams(substep=0.0), ValueError, r"substep must be in \(0.0, inf\]"),
    ("zero_time", "params_tolerance", lambda: M.MachineParams(tolerance=0.0), ValueError, r"tolerance must be in \(0.0, inf\]"),
    # 7. forgetting factor outside (0, 1]
    ("forgetting", "rls_zero", lambda: E.RecursiveLeastSquares(2, forgetting=0.0), ValueError, r"forgetting must be in \(0.0, 1.0\]"),
    ("forgetting", "rls_above", lambda: E.RecursiveLeastSquares(2, forgetting=1.01), ValueError, r"forgetting must be in \(0.0, 1.0\]"),
    ("forgetting", "identify", lambda: E.identify_arx(GOOD_Y, GOOD_U, 1, 1, forgetting=-0.5), ValueError, r"forgetting must be in \(0.0, 1.0\]"),
    ("forgetting", "str", lambda: str_(forgetting=2.0), ValueError, r"forgetting must be in \(0.0, 1.0\]"),
    # 8. t1 / alpha_o outside [0, 1)
    ("pole", "t1_one", lambda: str_(t1=1.0), ValueError, r"t1 must be in \[0.0, 1.0\)"),
    ("pole", "t1_negative", lambda: C.pole_placement_first_order(-0.9, 0.05, -0.1), ValueError, r"t1 must be in \[0.0, 1.0\)"),
    ("pole", "alpha_o", lambda: str_(observer_pole=1.2), ValueError, r"observer_pole must be in \[0.0, 1.0\)"),
    # 9. valve bounds reversed
    ("bounds_reversed", "str", lambda: str_(u_min=90.0, u_max=0.5), ValueError, "u_min must be < u_max"),
    ("bounds_reversed", "saturate", lambda: C.saturate(10.0, 50.0, 50.0), ValueError, "u_min must be < u_max"),
    ("bounds_reversed", "closed_loop", lambda: X.closed_loop_cycle(0.75, 80.0, 10.0, 3.1, theta0=[-0.9, 0.05]), ValueError, "u_min must be < u_max"),
    ("bounds_reversed", "square_wave", lambda: X.square_wave(10, 0.02, low=70.0, high=0.5), ValueError, "low must be < high"),
    # 10. valve bounds and openings outside 0-100 %
    ("bounds_range", "u_max", lambda: str_(u_max=120.0), ValueError, r"u_max must be in \[0.0, 100.0\]"),
    ("bounds_range", "u_min", lambda: C.saturate(1.0, -5.0, 90.0), ValueError, r"u_min must be in \[0.0, 100.0\]"),
    ("bounds_range", "u_manual", lambda: str_().step(1.0, 1.0, u_manual=101.0), ValueError, r"u_manual must be in \[0.0, 100.0\]"),
    ("bounds_range", "machine_u", lambda: M.InjectionMoldingMachine(seed=0).step(-1.0), ValueError, r"u must be in \[0.0, 100.0\]"),
    ("bounds_range", "policy", lambda: M.run_cycle(M.InjectionMoldingMachine(seed=0), 150.0, 0.1), ValueError, r"policy must be in \[0.0, 100.0\]"),
    ("bounds_range", "square_wave", lambda: X.square_wave(10, 0.02, low=-1.0), ValueError, r"low must be in \[0.0, 100.0\]"),
    # 11. non-integer model orders, counts and seeds
    ("non_integer", "na", lambda: E.identify_arx(GOOD_Y, GOOD_U, 1.5, 1), TypeError, "na must be an integer >= 0"),
    ("non_integer", "n_params", lambda: E.RecursiveLeastSquares(2.0), TypeError, "n_params must be an integer >= 1"),
    ("non_integer", "seed", lambda: M.InjectionMoldingMachine(seed=0.5), TypeError, "seed must be an integer >= 0"),
    ("non_integer", "regressor_k", lambda: E.arx_regressor(GOOD_Y, GOOD_U, 2.0, 1, 1), TypeError, "k must be an integer"),
    ("non_integer", "n_cycles", lambda: RL.fault_table(2.5), TypeError, "n_cycles must be an integer >= 1"),
    # 12. negative model orders and counts
    ("negative_int", "na", lambda: E.identify_arx(GOOD_Y, GOOD_U, -1, 1), ValueError, "na must be an integer >= 0"),
    ("negative_int", "nb", lambda: E.identify_arx(GOOD_Y, GOOD_U, 1, 0), ValueError, "nb must be an integer >= 1"),
    ("negative_int", "cycle", lambda: M.InjectionMoldingMachine(seed=0).reset(-1), ValueError, "cycle must be an integer >= 0"),
    ("negative_int", "delay", lambda: C.solve_diophantine([1.0, -0.9], [0.1], [1.0, -0.7], delay=0), ValueError, "delay must be an integer >= 1"),
    ("negative_int", "workers", lambda: RL.fault_table(1, workers=0), ValueError, "workers must be an integer >= 1"),
    # 13. n >= N in FPE, too little data
    ("n_ge_N", "fpe_equal", lambda: E.fpe(0.1, 10, 10), ValueError, "n_params must be < n_samples"),
    ("n_ge_N", "fpe_more", lambda: E.fpe(0.1, 12, 10), ValueError, "n_params must be < n_samples"),
    ("n_ge_N", "identify_short", lambda: E.identify_arx(GOOD_Y[:4], GOOD_U[:4], 2, 2), ValueError, "y must have more than"),
    ("n_ge_N", "n_over_N", lambda: E.n_over_N_from_ratio(0.1, 0.2), ValueError, "fpe_value must be >= vn"),
    # 14. wrong types
    ("type", "string_dt", lambda: MD.first_order_zoh(1.0, 0.05, "0.02"), TypeError, "dt must be a real number"),
    ("type", "bool_tau", lambda: C.pole_from_time_constant(True, 0.02), TypeError, "time_constant must be a real number"),
    ("type", "params", lambda: M.InjectionMoldingMachine(params={"dt": 1}), TypeError, "params must be a MachineParams"),
    ("type", "rls_options", lambda: str_(rls_options=[("dead_zone", 0.1)]), TypeError, "rls_options must be a dict"),
    ("type", "faults", lambda: F.FaultyMachine(M.InjectionMoldingMachine(seed=0), ["dropout"]), TypeError, "faults must be Fault instances"),
    ("type", "directional", lambda: E.RecursiveLeastSquares(2, directional=1), TypeError, "directional must be True or False"),
    # 15. estimator safeguards outside their range
    ("safeguard", "eig_order", lambda: E.RecursiveLeastSquares(2, eig_min=1.0, eig_max=0.5), ValueError, "eig_min must be < eig_max"),
    ("safeguard", "dead_zone", lambda: E.RecursiveLeastSquares(2, dead_zone=-1.0), ValueError, r"dead_zone must be in \[0.0, inf\]"),
    ("safeguard", "reset_interval", lambda: E.RecursiveLeastSquares(2, reset_interval=0), ValueError, "reset_interval must be an integer >= 1"),
    ("safeguard", "trace_max", lambda: E.RecursiveLeastSquares(2, trace_max=0.0), ValueError, "trace_max must be > 0"),
    # 16. unknown names
    ("unknown_name", "experiment", lambda: X.table3_settings("CP-9"), ValueError, r"experiment must be one of \['CP-1'"),
    ("unknown_name", "constant", lambda: PA.constant("t9"), ValueError, "name must be one of"),
    ("unknown_name", "scenario", lambda: RL.make_faults("meteor"), ValueError, "scenario must be one of"),
    ("unknown_name", "plant_kind", lambda: F.PlantChange(2.0, kind="colour"), ValueError, "kind must be one of"),
    ("unknown_name", "fault_table", lambda: RL.fault_table(1, scenarios=["none", "meteor"]), ValueError, "scenario must be one of"),
    ("unknown_name", "integrator", lambda: M.MachineParams(integrator="rk4"), ValueError, r"integrator must be one of \('trbdf2', 'euler'\)"),
    # 17. physical parameters outside their range
    ("param_range", "area_ratio", lambda: M.MachineParams(area_ratio=-4.0), ValueError, r"area_ratio must be in \(0.0, inf\]"),
    ("param_range", "gate_share", lambda: M.MachineParams(gate_share=1.5), ValueError, r"gate_share must be in \(0.0, 1.0\]"),
    ("param_range", "replace", lambda: M.MachineParams().replace(pressure_noise=-0.1), ValueError, r"pressure_noise must be in \[0.0, inf\]"),
    ("param_range", "slope", lambda: X.closed_loop_cycle(0.75, 0.5, 90.0, -3.1, theta0=[-0.9, 0.05]), ValueError, "slope must be > 0"),
    # 18. supervision: detector parameters and thresholds
    ("supervision", "threshold", lambda: SV.Thresholds(relation=-1.0), ValueError, r"relation must be a threshold in \[0, inf\]"),
    ("supervision", "window", lambda: SV.Supervisor(str_(), window=1), ValueError, "window must be an integer >= 2"),
    ("supervision", "nozzle_move", lambda: SV.Supervisor(str_(), nozzle_move=0.0), ValueError, "nozzle_move must be > 0"),
    ("supervision", "margin", lambda: SV.thresholds_from_statistics([{}], margin=0.5), ValueError, r"margin must be in \[1.0, inf\)"),
    ("supervision", "train_cycles", lambda: RL.train_thresholds(0), ValueError, "n_cycles must be an integer >= 1"),
    # 19. ensemble and calibration searches
    ("ensemble", "k", lambda: EN.task_specs(k=0), ValueError, "k must be an integer >= 1"),
    ("ensemble", "span", lambda: EN.task_specs(span=5.0), ValueError, r"span must be in \(0, 3\] decades"),
    ("ensemble", "shortfalls", lambda: EN.admissibility({}, {"1_eq34_r2": 0.0}), ValueError, "shortfalls must name the targets"),
    ("ensemble", "calibration_span", lambda: CA.calibrate(span=-1.0, start=M.MachineParams()), ValueError, "span must be > 0 decades"),
]
# fmt: on


@pytest.mark.parametrize(
    "call, exc, match", [c[2:] for c in CATALOGUE], ids=[f"{c[0]}-{c[1]}" for c in CATALOGUE]
)
def test_catalogue(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


def test_catalogue_covers_at_least_15_classes():
    assert len({c[0] for c in CATALOGUE}) >= 15


# -- data files: malformed or unit-less CSV and JSON ------------------------------------------------

# fmt: off
CSV_CASES = [
    ("missing_column", PA.table4, "model_order,equation,forgetting,vn_MPa2\n1,12,0.75,0.147\n", r"missing column\(s\) \['fpe_MPa2'\]"),
    ("unitless_header", PA.table4, "model_order,equation,forgetting,vn,fpe\n1,12,0.75,0.147,0.153\n", r"missing column\(s\) \['vn_MPa2', 'fpe_MPa2'\]"),
    ("not_a_number", PA.table3_experiments, "experiment,forgetting,u_min_percent,u_max_percent,slope_MPa_per_s\nCP-1,high,0.5,90,3.1\n", "column 'forgetting' is not float"),
    ("non_finite", PA.table3_experiments, "experiment,forgetting,u_min_percent,u_max_percent,slope_MPa_per_s\nCP-1,0.95,0.5,90,inf\n", "column 'slope_MPa_per_s' must hold finite"),
    ("short_line", PA.table2_staircase, "u_percent,first_cycle,last_cycle\n10,1\n", "line 2 does not have 3 fields"),
    ("long_line", PA.table2_staircase, "u_percent,first_cycle,last_cycle\n10,1,5,7\n", "line 2 does not have 3 fields"),
    ("empty_file", PA.table4, "", "no data rows"),
    ("header_only", PA.table1, "quantity,value,unit,note\n", "no data rows"),
    ("empty_unit", PA.table1, "quantity,value,unit,note\nsampling_interval,0.02,,\n", "column 'unit' is empty for quantity 'sampling_interval'"),
    ("no_unit_column", PA.table3, "quantity,value,note\nsampling_interval,0.02,\n", r"missing column\(s\) \['unit'\]"),
    ("constant_unitless", PA.constants, "name,value,unit,source\nt1,0.7,,text\n", "column 'unit' is empty for name 't1'"),
    ("constant_value", PA.constants, "name,value,unit,source\nt1,seven tenths,1,text\n", "column 'value' of 't1'"),
]
# fmt: on


@pytest.mark.parametrize(
    "loader, text, match", [c[1:] for c in CSV_CASES], ids=[c[0] for c in CSV_CASES]
)
def test_csv_loaders_name_the_wrong_column(tmp_path, loader, text, match):
    path = tmp_path / "table.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=match):
        loader(path)


def test_csv_loader_missing_file(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        PA.table4(tmp_path / "absent.csv")


def test_committed_data_files_pass_their_own_validation():
    loaders = (PA.table1, PA.table2, PA.table3, PA.table2_staircase, PA.table3_experiments)
    for loader in (*loaders, PA.table4, PA.constants):
        assert len(loader()) > 0
    assert M.load_machine_params().supply_pressure > 0


def _params_json(mutate):
    data = json.loads(M.MachineParams().to_json())
    mutate(data)
    return json.dumps(data)


# fmt: off
JSON_CASES = [
    ("not_json", "{parameters: 1", "not valid JSON"),
    ("no_parameters", json.dumps({"provenance": {}}), "missing 'parameters' object"),
    ("top_level_list", "[1, 2]", "missing 'parameters' object"),
    ("unitless", _params_json(lambda d: d["parameters"]["oil_volume"].pop("unit")), r"'oil_volume' must be in 'cm\^3', got unit None"),
    ("wrong_unit", _params_json(lambda d: d["parameters"]["supply_pressure"].update(unit="bar")), "'supply_pressure' must be in 'MPa'"),
    ("bare_value", _params_json(lambda d: d["parameters"].update(oil_volume=500.0)), "'oil_volume' needs a 'value' and a 'unit'"),
    ("unknown", _params_json(lambda d: d["parameters"].update(colour={"value": 1, "unit": "1"})), "unknown parameter 'colour'"),
    ("missing", _params_json(lambda d: d["parameters"].pop("melt_density")), r"missing parameter\(s\) \['melt_density'\]"),
    ("out_of_range", _params_json(lambda d: d["parameters"]["melt_density"].update(value=-1.0)), r"melt_density must be in \(0.0, inf\]"),
]
# fmt: on


@pytest.mark.parametrize("text, match", [c[1:] for c in JSON_CASES], ids=[c[0] for c in JSON_CASES])
def test_json_parameter_files(tmp_path, text, match):
    path = tmp_path / "params.json"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=match):
        M.load_machine_params(path)


def test_json_wrong_value_type(tmp_path):
    path = tmp_path / "params.json"
    path.write_text(_params_json(lambda d: d["parameters"]["melt_density"].update(value="0.95")))
    with pytest.raises(TypeError, match="melt_density must be a real number"):
        M.load_machine_params(path)


# -- nothing half-written on disk after a failure ---------------------------------------------------


def test_failed_writes_leave_nothing_behind(tmp_path, monkeypatch):
    from molding.reporting import plotting
    from molding.utils import paths

    monkeypatch.setitem(paths._OUT, "results", tmp_path)
    with pytest.raises(TypeError):
        plotting.write_json("bad.json", {"x": object()})
    assert list(tmp_path.iterdir()) == []
    target = tmp_path / "keep.txt"
    paths.atomic_write_text(target, "old\n")

    def boom(self, other):
        raise OSError("disk full")

    monkeypatch.setattr(Path, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        paths.atomic_write_text(target, "new\n")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_rls_skips_non_finite_samples_without_spreading_nan():
    rls = E.RecursiveLeastSquares(2, forgetting=0.9)
    assert math.isnan(rls.update([NAN, 1.0], 1.0))
    assert math.isnan(rls.update([1.0, 1.0], INF))
    assert rls.n_skipped == 2 and np.all(np.isfinite(rls.theta)) and np.all(np.isfinite(rls.P))
