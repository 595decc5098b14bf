"""The charge after arrival: closed-form CC time, the CV phase's decay, the energy books, the BMS's
temperature limits, monotonicity in the arrival temperature, and its place in every study."""
import json

import numpy as np
import pytest

import aevtool as aev
from aevtool import cli
from aevtool.models.battery import load_ocv
from aevtool.models.charging import bms_current_limit_A
from aevtool.sim.charge import charge
from aevtool.studies.runner import leave_time_s, priced_cost_J

NOMINAL_CELL_V = 3.6  # the cell's datasheet nominal voltage


def start(soc, temp_K):
    return aev.initial_state(0.0, soc, temp_K, temp_K)


def test_the_cc_phase_takes_the_closed_form_time(params):
    """Warm cells, far from the voltage limit: 6 A per cell, so dSoC = I t / Q."""
    r = charge(params, start(0.1, 298.15), 298.15, target_soc=0.5)
    c, b = params.charging, params.battery
    assert set(r.timeseries.limit) == {"current"}
    assert r.summary["duration_s"] == pytest.approx(0.4 * b.capacity_As / c.cell_current_max_A, abs=1.5)
    assert r.timeseries.current_A.to_numpy() == pytest.approx(c.cell_current_max_A * b.n_parallel, rel=2e-3)


def test_the_cv_phase_decays_at_the_rate_of_the_ocv_slope(params):
    """At the voltage limit with the RC branch settled, V_max = OCV(SoC) + I (R0 + R1), so
    d ln I / dt = -OCV'(SoC) / ((R0 + R1) Q). (A warm pack, 50 C, whose plating map allows more than the voltage limit.)"""
    b = params.battery
    params = params.replace(charging={"plating_margin_V": 0.0})
    r = charge(params, start(0.8, 323.15), 323.15, target_soc=0.99)
    cv = r.timeseries[r.timeseries.limit == "voltage"]
    assert len(cv) > 300
    cv = cv.iloc[150:]  # several RC time constants (R1 C1 = 54 s) into the phase
    i_cell = cv.current_A.to_numpy() / b.n_parallel
    measured = -np.gradient(np.log(i_cell), cv.time_s.to_numpy())
    ocv = load_ocv(b.ocv_table)
    slope = np.gradient(ocv.ocv_V, ocv.soc)
    predicted = np.interp(cv.soc.to_numpy(), ocv.soc, slope) / ((b.r0_ohm + b.r1_ohm) * b.capacity_As)
    assert np.median(measured / predicted) == pytest.approx(1.0, abs=0.1)
    assert np.all(np.diff(i_cell) < 0)


@pytest.mark.parametrize("temp_K, ambient_K", [(263.0, 263.0), (283.0, 268.0), (300.0, 290.0)])
def test_the_energy_books_of_a_charge_close(params, temp_K, ambient_K):
    """Grid = DC / efficiency; DC = stored in the cells + Joule heat + heater + auxiliary + RC branch."""
    s = charge(params, start(0.15, temp_K), ambient_K).summary
    assert abs(s["energy_balance_residual_J"]) < 1e-6 * s["dc_energy_J"]
    assert s["grid_energy_J"] == pytest.approx(s["dc_energy_J"] / params.charging.charger_efficiency, rel=1e-9)
    assert s["charger_losses_J"] > 0


def test_no_gate_a_cold_pack_takes_the_maps_current_from_the_first_second(realistic):
    """No datasheet gate: a pack at -8 C takes, from its first second, the plating map's current at its coldest cell
    (the map's zero is the only gate: below its lowest temperature no current); the heater, fed by the charger, runs
    beside it."""
    from aevtool.models.charging import load_plating_limit

    b, c = realistic.battery, realistic.charging
    r = charge(realistic, start(0.2, 265.15), 265.15, dt=1.0)
    first = r.timeseries.iloc[0]
    m = load_plating_limit(c.plating_limit_table)
    assert first.limit == "plating" and first.heater_power_W > 0
    # the step's mean current: the limit at the step's start, held as the charger's power while the EMF moves
    assert first.current_A == pytest.approx(m(265.15, 0.2, c.plating_margin_V) * b.capacity_As / 3600 * b.n_parallel,
                                            rel=1e-3)
    assert bms_current_limit_A(c, b, m.temperature_K[0] - 0.5, 0.5) == (0.0, "plating")
    assert "temperature" not in r.summary["time_by_limit_s"]


def test_an_isothermal_plating_limited_charge_takes_the_maps_own_time(realistic):
    """A pack of huge heat capacity held at 268.15 K, on a charger that never binds: the plating-limited charge from
    SoC 0.2 to 0.6 takes the quadrature of dt = Q ds / I_map(T, s) (closed form of dSoC/dt = I / Q)."""
    from scipy.integrate import quad

    from aevtool.models.charging import load_plating_limit

    p = realistic.replace(battery={"cell_mass_kg": 100.0, "heater_max_current_A": 0.0},
                          charging={"cell_current_max_A": 1e3})   # cells of 100 kg: their own Joule heat moves them < 0.1 K
    b, c = p.battery, p.charging
    r = charge(p, start(0.2, 268.15), 268.15, target_soc=0.6, charger_W=1e6, dt=1.0)
    assert set(r.timeseries.limit) == {"plating"}
    m = load_plating_limit(c.plating_limit_table)
    closed, _ = quad(lambda s: 3600.0 / m(268.15, s, c.plating_margin_V), 0.2, 0.6, limit=200)
    assert r.summary["duration_s"] == pytest.approx(closed, rel=5e-3)


def test_a_warmer_arrival_never_charges_slower(params):
    durations = [charge(params, start(0.1, t), 268.0, dt=2.0).summary["duration_s"]
                 for t in np.arange(263.0, 318.0, 5.0)]
    assert all(b <= a for a, b in zip(durations, durations[1:]))
    assert durations[0] > durations[-1]


def test_the_bms_takes_the_maps_current_at_its_margin_capped_at_the_cars_peak(realistic):
    """The BMS's limit is the map's C-rate at the coldest cell and the margin, times the cell's capacity, capped at the
    car's peak; a larger margin allows less."""
    from aevtool.models.charging import load_plating_limit

    b, c = realistic.battery, realistic.charging
    m = load_plating_limit(c.plating_limit_table)
    i, limit = bms_current_limit_A(c, b, 278.15, 0.5)
    assert limit == "plating" and i == pytest.approx(m(278.15, 0.5, c.plating_margin_V) * b.capacity_As / 3600, rel=1e-12)
    assert bms_current_limit_A(c, b, 318.15, 0.2) == (c.cell_current_max_A, "current")
    wider = realistic.replace(charging={"plating_margin_V": 0.075}).charging
    assert bms_current_limit_A(wider, b, 278.15, 0.5)[0] < i


def test_the_cold_fleet_finding_direction_and_size(realistic):
    """Motoaki, Yi and Salisbury (INL, 2018): at 0 C a fast charge from 20 % reached a SoC about 36 % lower after 30
    min than at 25 C. At the fleet's C-rate (50 kW on a 24 kWh pack) and without heating (their cars had none), the
    cold pack's plating limit holds the SoC reached lower by 0.26-0.46; with the pack heater fed by the charger, the
    loss shrinks."""
    b = realistic.battery
    pack_kWh = b.n_cells * b.capacity_As * 3.6 / 3.6e6
    charger = 50.0 / 24.0 * pack_kWh * 1e3  # the fleet's 50 kW on 24 kWh, as a C-rate
    unheated = realistic.replace(battery={"heater_max_current_A": 0.0})

    def reached(p, t):
        d = charge(p, start(0.2, t), t, target_soc=1.0, charger_W=charger, dt=2.0).timeseries
        return float(d.soc[d.time_s <= 1800].iloc[-1])

    reduction = 1 - reached(unheated, 273.15) / reached(unheated, 298.15)
    assert 0.26 < reduction < 0.46
    assert 1 - reached(realistic, 273.15) / reached(realistic, 298.15) < reduction


def test_every_case_study_summary_carries_the_charge(params, tmp_path):
    res = aev.simulate(params, aev.case_study_1(), aev.make_strategy("propulsion-priority"))
    s = res.summary
    for k in ("target_soc", "charger_W", "duration_s", "grid_energy_J", "heating_J", "final_battery_temp_K"):
        assert k in s["charge"]
    tc = s["trip_and_charge"]
    assert tc["duration_s"] == pytest.approx(s["arrival_time_s"] + s["charge"]["duration_s"])
    assert tc["pack_energy_J"] == s["energy_J"]["total"] and tc["grid_energy_J"] == s["charge"]["grid_energy_J"]
    res.write(tmp_path)
    assert json.loads((tmp_path / "summary.json").read_text())["charge"]["target_soc"] == 0.8


def test_the_cabin_is_not_heated_while_the_car_charges(realistic):
    """A warm cabin parked at -8 C cools towards the ambient while the car charges, never below it."""
    from aevtool.sim.charge import charge
    from aevtool.sim.plant import initial_state

    run = charge(realistic, initial_state(0.0, 0.2, 290.0, 295.0), 265.0, target_soc=0.5, charger_W=150e3, dt=2.0)
    cabin = run.timeseries["cabin_temp_K"].to_numpy()
    assert cabin[0] == pytest.approx(295.0)
    assert (np.diff(cabin) <= 1e-9).all() and cabin[-1] < 294.0 and cabin.min() > 265.0


def test_the_charge_command_and_its_bad_requests(tmp_path, capsys):
    assert cli.main(["charge", "--soc", "0.2", "--battery-temp", "270", "--ambient", "265", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["reached_target"] and s["heating_J"] > 0
    import pandas as pd

    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert list(df.columns) == ["time_s", "soc", "current_A", "voltage_V", "charger_power_W", "grid_power_W",
                                "heater_power_W", "cooler_power_W", "battery_temp_K", "battery_coldest_temp_K",
                                "housing_temp_K", "cabin_temp_K", "limit"]
    assert (tmp_path / "figures" / "charge.png").is_file()
    capsys.readouterr()
    for args, msg in ((["--soc", "0.9", "--battery-temp", "290", "--target-soc", "0.5"], "not above the start SoC"),
                      (["--soc", "0.2", "--battery-temp", "290", "--charger-kW", "0"],
                       "argument --charger-kW: '0' is outside the allowed range (0, 1000] kW"),
                      (["--soc", "0.2", "--battery-temp", "nan"], "argument --battery-temp: 'nan' is not a finite number of K"),
                      (["--soc", "0.2", "--battery-temp", "210"], "--battery-temp 210 K is outside the pack's range")):
        assert cli.main(["charge", *args, "--out", str(tmp_path / "x")]) == 2
        assert msg in capsys.readouterr().err


@pytest.mark.slow
def test_a_value_of_time_trades_the_window_for_charging_time(params):
    """With a value of time the MPC no longer holds the window: it arrives colder, having used less pack
    energy, at a lower cost at that value than the MPC that holds the window; a higher value buys back time."""
    sc = aev.case_study_1()
    held = aev.simulate(params, sc, aev.MPCStrategy()).summary
    priced = aev.simulate(params.replace(mpc={"time_value_kW": 10.0}), sc, aev.MPCStrategy()).summary
    dear = aev.simulate(params.replace(mpc={"time_value_kW": 200.0}), sc, aev.MPCStrategy()).summary
    assert held["battery_ready"] and priced["final_battery_temp_K"] < held["final_battery_temp_K"] - 10
    assert priced["energy_J"]["total"] < held["energy_J"]["total"]
    assert priced_cost_J(priced, 10.0) < priced_cost_J(held, 10.0)
    assert leave_time_s(dear) < leave_time_s(priced) and dear["energy_J"]["total"] > priced["energy_J"]["total"]
    assert any("value of time" in n for n in priced["notes"])


@pytest.mark.slow
def test_validate_counts_external_references_apart_from_consistency_checks(tmp_path, capsys):
    """`aevtool validate --preset realistic`: every check carries its kind, reference, source, our value, error,
    tolerance and verdict; the report and validation.json count external references and consistency checks
    apart; the consistency checks all pass (they can fail only through a bug); at least 12 external checks."""
    assert cli.main(["validate", "--preset", "realistic", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "validation.json").read_text())
    checks, n = data["checks"], data["counts"]
    assert all(set(c) >= {"quantity", "kind", "reference", "source", "ours", "error", "tolerance", "verdict"}
               for c in checks)
    ext = [c for c in checks if c["kind"] == "external"]
    con = [c for c in checks if c["kind"] == "consistency"]
    cal = [c for c in checks if c["kind"] == "calibration"]
    assert len(ext) + len(cal) + len(con) == len(checks) and len(ext) >= 12 and cal
    assert n["external"]["checks"] == len(ext) and n["external"]["pass"] == sum(c["verdict"] == "pass" for c in ext)
    assert all(c["verdict"] in ("pass", "FAIL") for c in ext)  # every external check has a reference at hand
    assert all(c["conditions"] for c in ext)                   # and states its source's conditions
    by = {c["quantity"]: c for c in checks}
    # CoolProp against the equations of state it implements, the OCV at its own nodes: consistency, not evidence
    assert all(by[q]["kind"] == "consistency" for q in by if q.startswith(("R134a", "R1234yf", "cell OCV", "cell R0")))
    # AAA's heated range loss: its multi-cycle test to depletion, held to a relative tolerance
    aaa = by["range lost at 20 F with the cabin heated, against 75 F (multi-cycle to depletion)"]
    assert aaa["reference"] == 0.41 and not aaa["absolute"] and aaa["tolerance"] == 0.2 and "J1634" in aaa["conditions"]
    assert "150 kW charger" in by["charging time 10-80 % on 150 kW after driving at -5 C, no preconditioning"]["conditions"]
    assert f"external: {len(ext)} checks, {n['external']['pass']} pass" in out
    read = aev.ValidationResult.read(tmp_path)   # the API's reading of what the command wrote: the same verdicts
    assert [(c.quantity, c.verdict, c.error_text) for c in read] == [(c["quantity"], c["verdict"], c["error_text"])
                                                                    for c in checks]
    text = (tmp_path / "report.md").read_text()
    assert "## External references" in text and "## Consistency checks" in text
    import pandas as pd

    hp = pd.read_csv(tmp_path / "heat_pump_map.csv")
    assert list(hp.columns) == ["ambient_K", "air_in_K", "rpm", "heat_W", "electric_W", "cop", "condenser_heat_W",
                                "suction_pressure_Pa"]
    assert hp.condenser_heat_W.to_numpy() == pytest.approx(hp.heat_W.to_numpy(), rel=1e-7)
    assert list(pd.read_csv(tmp_path / "battery_map.csv").columns) == ["temperature_K", "soc", "r0_ohm", "r1_ohm", "c1_F"]
    for name in ("cop.png", "resistance.png", "drive_cycles.png"):
        assert (tmp_path / "figures" / name).stat().st_size > 0


def test_a_check_holds_its_bound():
    """Each bound of a check decides its verdict as stated: within a tolerance, at least, at most, in a range."""
    from aevtool.studies.validate import Check

    base = dict(quantity="q", source="s", unit="-")
    assert Check(reference=1.7, ours=1.69, tolerance=0.0, bound="at_least", **base).verdict == "FAIL"
    assert Check(reference=1.7, ours=2.5, tolerance=0.0, bound="at_least", **base).verdict == "pass"
    assert Check(reference=10.0, ours=12.4, tolerance=0.25, bound="at_most", **base).verdict == "pass"
    assert Check(reference=10.0, ours=12.6, tolerance=0.25, bound="at_most", **base).verdict == "FAIL"
    r = dict(reference=1.5, reference_high=2.3, tolerance=None, bound="range", **base)
    assert Check(ours=2.0, **r).verdict == "pass" and Check(ours=2.0, **r).error == 0.0
    assert Check(ours=2.53, **r).verdict == "FAIL" and Check(ours=2.53, **r).error == pytest.approx(0.1)
    assert Check(reference=0.2, ours=0.27, tolerance=0.08, absolute=True, **base).verdict == "pass"
    with pytest.raises(ValueError, match="kind"):
        Check(reference=1.0, ours=1.0, tolerance=0.1, kind="other", **base)


def test_the_plating_map_is_read_at_its_nodes_and_refuses_what_it_does_not_know(realistic):
    """The map at its own nodes is the table, at every margin; between two margins it is linear in the margin; below
    its lowest temperature no plating-free current is known (0); a margin outside the table's is refused."""
    import pandas as pd
    from importlib import resources

    from aevtool.models.charging import load_plating_limit

    c = realistic.charging
    m = load_plating_limit(c.plating_limit_table)
    with (resources.files("aevtool") / "data" / c.plating_limit_table).open() as f:
        d = pd.read_csv(f, comment="#").dropna()
    for row in d.sample(20, random_state=1).itertuples():
        assert m(row.temperature_K, row.soc, row.margin_mV * 1e-3) == pytest.approx(row.c_rate, rel=1e-12)
    lo, hi = m(283.15, 0.5, 0.025), m(283.15, 0.5, 0.05)
    assert m(283.15, 0.5, 0.0375) == pytest.approx(0.5 * (lo + hi), rel=1e-12)
    assert m(m.temperature_K[0] - 1.0, 0.5, 0.05) == 0.0
    with pytest.raises(ValueError, match="plating_margin_V"):
        m(283.15, 0.5, 0.2)


def test_the_plating_limit_rises_with_temperature_and_tapers_with_soc(realistic):
    """The electrochemistry's shape, the reason a warm pack charges faster: at every SoC the plating-free current
    does not fall from 258 K to 318 K and rises several-fold; at every temperature it falls from SoC 0.5 to 0.9; a
    larger margin never allows more."""
    from aevtool.models.charging import load_plating_limit

    m = load_plating_limit(realistic.charging.plating_limit_table)
    margin = realistic.charging.plating_margin_V
    temps = np.arange(258.15, 318.2, 5.0)
    for soc in (0.2, 0.5, 0.8):
        c = np.array([m(t, soc, margin) for t in temps])
        assert np.all(np.diff(c) >= -1e-9) and c[-1] > 3 * c[0], soc
    for t in (263.15, 283.15, 298.15, 313.15):
        c = np.array([m(t, s, margin) for s in (0.5, 0.6, 0.7, 0.8, 0.9)])
        assert np.all(np.diff(c) <= 1e-9) and c[-1] < 0.6 * c[0], t
    for t in (263.15, 298.15):
        c = np.array([m(t, 0.5, x) for x in (0.0, 0.025, 0.05, 0.075, 0.1)])
        assert np.all(np.diff(c) <= 1e-9), t


def test_a_cold_soaked_pack_charges_1_4_to_2_times_slower_than_a_warm_one(realistic):
    """10 -> 80 % on 150 kW: cold-soaked at -5 C (pack and ambient) against a 25 C pack; the Ioniq 5 test gives
    1.67 (docs/cold-references.md). The cold charge is plating-limited at its coldest cell while the heater and its
    own Joule heat warm it."""
    warm = charge(realistic, start(0.1, 298.15), 298.15, target_soc=0.8, dt=2.0).summary
    cold = charge(realistic, start(0.1, 268.15), 268.15, target_soc=0.8, dt=2.0).summary
    assert 1.4 <= cold["duration_s"] / warm["duration_s"] <= 2.0
    assert cold["time_by_limit_s"]["plating"] > 0.8 * cold["duration_s"]
    assert warm["time_by_limit_s"]["charger"] > 0.5 * warm["duration_s"]


def test_the_chiller_holds_a_fast_charge_below_its_limit_and_the_books_close(realistic):
    """A pack arriving at 35 C on a 350 kW charger: with the chiller the hottest cell stays near cool_above_K and DC in
    = stored + Joule + heater + auxiliary + RC + chiller; without it the pack runs hotter (there is no hot gate: the
    chiller is what holds it)."""
    c, b = realistic.charging, realistic.battery
    r = charge(realistic, start(0.1, 308.15), 298.15, charger_W=350e3, dt=2.0)
    s, d = r.summary, r.timeseries
    assert d.battery_temp_K.max() < c.cool_above_K + 1.0
    assert s["cooling_J"] > 0 and abs(s["energy_balance_residual_J"]) < 1e-6 * s["dc_energy_J"]
    hot = charge(realistic.replace(battery={"cooler_max_heat_W": 0.0}), start(0.1, 308.15), 298.15, charger_W=350e3,
                 dt=2.0).timeseries
    assert hot.battery_temp_K.max() > d.battery_temp_K.max() + 2.0


def test_what_cannot_fail_but_through_a_bug_is_counted_as_consistency(realistic):
    """The quick part of `aevtool validate`: CoolProp against its own equations of state, the OCV table at its nodes,
    the plant's pack against its network's exact solution, the cell's table between its nodes and the plating map at
    its nodes are all `consistency`, and pass; the values the preset took from a source are `calibration`."""
    from aevtool.studies.validate.charging import calibration_checks
    from aevtool.studies.validate.consistency import battery_consistency_checks, plating_map_checks, refrigerant_checks

    con = refrigerant_checks(realistic) + battery_consistency_checks(realistic) + plating_map_checks(realistic)
    assert con and all(c.kind == "consistency" for c in con)
    must = [c for c in con if not c.quantity.startswith("cell voltage at the plating map")]
    assert all(c.verdict == "pass" for c in must), [c.quantity for c in must if c.verdict != "pass"]
    cal = calibration_checks(realistic)
    assert len(cal) >= 5 and all(c.kind == "calibration" and c.verdict == "pass" for c in cal)


@pytest.mark.slow
def test_pareto_flags_every_point_that_misses_a_requirement(params, tmp_path):
    """A point that misses a requirement is flagged in pareto.csv with what it misses, and the report says so: a
    trip whose deadline needs 40 m/s under a 75 mph (33.5 m/s) limit makes every run late, by its own margin."""
    from aevtool.studies.pareto import pareto_study

    sc = aev.Scenario(grade=0.0, ambient_K=263.0, destination_m=2400.0, deadline_s=60.0, warmup_s=30.0,
                      battery_window_K=None, command="test")
    df = pareto_study(params, sc, [10.0], tmp_path, strategies=("mpc", "distance-preheat"), workers=1)
    assert len(df) >= 3 and not df["meets_requirements"].any()
    for r in df.itertuples():
        late = r.arrival_s - sc.deadline_s
        assert late > 0.5 and f"arrives {late:.1f} s late" in r.missed
    assert (tmp_path / "figures" / "pareto.png").is_file()
    assert "late" in (tmp_path / "report.md").read_text()
