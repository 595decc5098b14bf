"""Energy books of the coupled plant, and its convergence in dt."""
import numpy as np
import pytest
from conftest import Scripted
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aevtool.control.baselines import HeatFromStart
from aevtool.models.profiles import Sinusoid, constant
from aevtool.sim.plant import Command, initial_state
from aevtool.sim.scenario import Scenario
from aevtool.sim.simulate import energies_J, simulate
from aevtool.studies.case_studies import case_study_1


def random_law(seed):
    rng = np.random.default_rng(seed)

    def law(p, s):
        return Command(float(rng.uniform(-6000, 6000)), s.battery_temp_K + float(rng.uniform(-2, 6)),
                       s.cabin_temp_K + float(rng.uniform(-2, 6)))

    return law


def hilly(ambient, speed, soc, duration):
    return Scenario(name="hilly", command="test", grade=Sinusoid(0.0, 0.15, 900.0), ambient_K=Sinusoid(ambient, 3.0, 200.0),
                    initial=initial_state(speed, soc, 290.0, 280.0), max_time_s=duration, speed_max_mps=60.0)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31), ambient=st.floats(245.0, 290.0), speed=st.floats(0.0, 35.0),
       soc=st.floats(0.3, 0.9))
def test_energy_books_close_under_random_commands(params, seed, ambient, speed, soc):
    r = simulate(params, hilly(ambient, speed, soc, 120.0), Scripted(random_law(seed)))
    df, steps = r.timeseries, r.timeseries.iloc[:-1]
    b = params.battery
    # battery_power = propulsion + hvac + heater + auxiliary at every row
    parts = steps.propulsion_power_W + steps.hvac_power_W + steps.heater_power_W + steps.auxiliary_power_W
    np.testing.assert_allclose(steps.battery_power_W, parts, rtol=1e-12, atol=1e-9)
    # the pack current's integral is the SoC change
    charge = steps.pack_current_A.sum() * 1.0
    assert charge == pytest.approx((df.soc.iloc[0] - df.soc.iloc[-1]) * b.capacity_As * b.n_parallel, rel=1e-9, abs=1e-6)
    # chemical energy = energy at the terminals + heat in the resistors + energy stored in C1
    e = energies_J(df, 1.0)
    stored = b.n_cells * 0.5 * b.c1_F * (df.vc_V.iloc[-1] ** 2 - df.vc_V.iloc[0] ** 2)
    assert steps.rc_power_W.sum() == pytest.approx(stored, rel=1e-9, abs=1e-6)  # C1 constant in this preset
    chem = steps.chemical_power_W.sum()
    assert chem == pytest.approx(e["total"] + steps.joule_heat_W.sum() + stored, rel=1e-6, abs=50.0)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31), ambient=st.floats(245.0, 290.0), soc=st.floats(0.3, 0.9))
def test_energy_books_close_with_c1_following_temperature_and_soc(realistic, seed, ambient, soc):
    """With C1(T, SoC) the plant holds C1 over each step: the chemical energy is the terminal energy plus the
    Joule heat plus what the capacitors store step by step, while C1 V_c^2 / 2 at the two ends differs from it."""
    from aevtool.models.battery import Battery

    r = simulate(realistic, hilly(ambient, 20.0, soc, 120.0), Scripted(random_law(seed)))
    df, steps = r.timeseries, r.timeseries.iloc[:-1]
    halves = (steps.cell_near_temp_K.to_numpy(), steps.cell_far_temp_K.to_numpy())   # C1 of the cell's two halves
    c1 = Battery(realistic.battery).c1_F(halves, steps.soc.to_numpy())
    assert np.ptp(c1) > 0.0
    held = realistic.battery.n_cells * 0.5 * c1 * (df.vc_V.to_numpy()[1:] ** 2 - df.vc_V.to_numpy()[:-1] ** 2)
    np.testing.assert_allclose(steps.rc_power_W.to_numpy(), held, rtol=1e-9, atol=1e-9)
    e = energies_J(df, 1.0)
    assert steps.chemical_power_W.sum() == pytest.approx(e["total"] + steps.joule_heat_W.sum() + held.sum(),
                                                         rel=1e-6, abs=50.0)


def test_halving_dt_changes_energies_by_less_than_half_a_percent(params):
    sc = case_study_1()
    coarse = simulate(params, sc, HeatFromStart(), dt=1.0).summary["energy_J"]
    fine = simulate(params, sc, HeatFromStart(), dt=0.5).summary["energy_J"]
    for k in ("propulsion", "hvac", "heater", "total"):
        assert fine[k] == pytest.approx(coarse[k], rel=5e-3), k


def test_battery_empty_ends_the_run(params):
    sc = hilly(268.0, 30.0, 0.051, 600.0)
    r = simulate(params, sc, Scripted(lambda p, s: Command(3000.0, s.battery_temp_K + 5, s.cabin_temp_K + 3)))
    assert r.summary["end_reason"] == "battery empty"
    assert any("SoC fell below soc_min" in n for n in r.summary["notes"])


def test_rc_branch_shorter_than_dt_is_refused(params):
    p = params.replace(battery={"c1_F": 10.0})
    with pytest.raises(ValueError, match="r1_ohm \\* battery.c1_F"):
        simulate(p, hilly(268.0, 20.0, 0.5, 10.0), Scripted(lambda p, s: Command(0.0, 0.0, 0.0)))


def test_a_full_heater_command_is_held_to_ohms_law_and_the_bms_cuts_it_at_the_limit(params):
    """Parked at SoC 0.2, the heater at full command passes V_t / R_h (below its 90 A limit) and
    dissipates V_t^2 / R_h; at the pack's upper temperature the BMS cuts it."""
    from aevtool.models.battery import Battery

    bat = Battery(params.battery)
    law = lambda p, s: Command(0.0, s.coldest_cell_temp_K + 100.0, s.cabin_temp_K)  # noqa: E731
    sc = Scenario(name="parked", command="test", grade=constant(0.0), ambient_K=constant(280.0),
                  initial=initial_state(0.0, 0.2, 316.0, 290.0), max_time_s=400.0)
    r = simulate(params, sc, Scripted(law))
    df = r.timeseries.iloc[:-1]
    on = df[df.heater_power_W > 0]
    assert len(on) > 5
    assert (on.heater_current_A <= on.pack_voltage_V / params.battery.heater_resistance_ohm + 1e-9).all()
    assert (on.heater_current_A < params.battery.heater_max_current_A).all()
    assert on.heater_power_W.to_numpy() == pytest.approx((on.pack_voltage_V**2 / params.battery.heater_resistance_ohm).to_numpy(), rel=2e-3)
    assert r.events["heater_saturated"] > 0 and r.events["heater_cut_at_temp_max"] > 0
    assert df.battery_temp_K.max() < params.battery.temp_max_K + 0.2  # held at the limit, no runaway
    assert bat.heater_current_limit_A(bat.pack_ocv_V(0.2)) < 90.0


@pytest.mark.parametrize("preset", ["paper", "realistic"])
def test_the_plants_scalar_path_gives_the_arrays_numbers(preset):
    """The motor's force limits and the heater's current limit take plain floats without numpy (the plant's
    step) and arrays with it (the MPC's plan): the same numbers, bit for bit, on either path."""
    from aevtool.models.battery import Battery
    from aevtool.models.vehicle import motor_force_limits_N
    from aevtool.params import load_preset

    p = load_preset(preset)
    speeds = np.linspace(0.0, 60.0, 61)
    for v, lo, hi in zip(speeds, *motor_force_limits_N(p.vehicle, speeds)):
        assert motor_force_limits_N(p.vehicle, float(v)) == (lo, hi)
    bat = Battery(p.battery)
    volts = np.linspace(-10.0, 500.0, 52)
    for v, limit in zip(volts, bat.heater_current_limit_A(volts)):
        assert bat.heater_current_limit_A(float(v)) == limit


def test_a_run_ends_where_its_stop_condition_says_and_gives_its_reason(params):
    """simulate's stop_when: the run ends after the first step at which it answers, with its answer as the reason,
    not reached; without it the same run goes on to its time limit."""
    sc = hilly(270.0, 20.0, 0.6, 120.0)
    run = simulate(params, sc, HeatFromStart(), stop_when=lambda s: "past 500 m" if s.position_m > 500.0 else None)
    ts = run.timeseries
    assert run.summary["end_reason"] == "past 500 m" and run.summary["reached"] is None
    assert ts["position_m"].iloc[-1] > 500.0 and ts["position_m"].iloc[-2] <= 500.0
    assert simulate(params, sc, HeatFromStart()).summary["duration_s"] == pytest.approx(120.0)
