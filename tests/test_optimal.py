"""The optimal reference: its step against the plant's, a closed-form optimum, and the optimum against
every strategy on the same scenarios."""
from __future__ import annotations

import math

import numpy as np
import pytest

from aevtool.control.optimal.dynamics import StepModel
from aevtool.control.optimal.ocp import ARRIVAL_MARGIN_M, OptimalControlError, solve_optimal
from aevtool.control.registry import CONTROLLERS, make_strategy
from aevtool.models.profiles import Sinusoid, Tabulated, constant
from aevtool.models.vehicle import propulsion_power_W, resistive_force_N, split_force
from aevtool.sim import lower_level
from aevtool.sim.plant import Command, Plant, PlantState, initial_state
from aevtool.sim.scenario import Scenario
from aevtool.sim.simulate import cruise_force_N, simulate
from aevtool.studies.runner import meets_requirements

pytest.importorskip("casadi")


def _plant_and_step_agree(params, grade, ambient, rng, trials=40):
    plant = Plant(params)
    model = StepModel(params, grade, 1.0, (0.05, 0.35))
    worst = 0.0
    b = params.battery
    for k in range(trials):
        t_cells = float(rng.uniform(285, 315))
        lumped = plant.network.size == 1   # a pack of one node is at one temperature; otherwise its nodes differ
        s = PlantState(float(rng.uniform(0, 600)), float(rng.uniform(0, 9000)), float(rng.uniform(15, 33)),
                       float(rng.uniform(0.1, 0.3)), float(rng.uniform(0, 0.05)), t_cells,
                       float(rng.uniform(275, 297)), float(rng.uniform(275, 297)),
                       t_cells if lumped else float(rng.uniform(285, 315)), t_cells if lumped else float(rng.uniform(285, 315)))
        heater_A = float(rng.uniform(0, 85)) if k % 3 else 0.0
        rpm = float(rng.uniform(0, 7000)) if k % 4 else 0.0
        force = float(rng.uniform(-4000, 4000))
        cmd = Command(force, lower_level.battery_setpoint_for_current_K(params.controllers, s.coldest_cell_temp_K, heater_A),
                      lower_level.cabin_setpoint_for_rpm_K(params.controllers, s.cabin_temp_K, rpm),
                      ptc_power_W=float(rng.uniform(0.0, params.hvac.ptc_max_power_W)))
        new, rec = plant.step(s, cmd, grade, ambient, 1.0)
        row = rec.row
        split = split_force(params.vehicle, force, s.speed_mps)
        other = (propulsion_power_W(params.vehicle, split.motor_N, s.speed_mps) + row["hvac_power_W"]
                 + row["ptc_power_W"] + params.auxiliary.power_W) / plant.battery.n_cells
        g, _, _ = plant.heater_conductance_S(s, row["heater_current_A"], other)
        duty = g * b.heater_resistance_ohm * b.n_parallel / b.n_series
        ptc = row["ptc_power_W"]
        u = [max(split.motor_N, 0.0), min(split.motor_N, 0.0), split.friction_N, duty, row["compressor_rpm"],
             row["air_in_temp_K"] - ptc / plant.air_flow_WpK, ptc]
        y1, out = model(model.state_vector(s), u, [ambient(s.time_s), ambient(s.time_s + 0.5), ambient(s.time_s + 1.0)])
        ref = model.state_vector(new)
        worst = max(worst, float(np.max(np.abs(y1 - ref) / np.maximum(np.abs(ref), 1e-3))))
        worst = max(worst, abs(out[0] - row["chemical_power_W"]) / max(abs(row["chemical_power_W"]), 1.0),
                    abs(out[1] - row["battery_power_W"]) / max(abs(row["battery_power_W"]), 1.0))
        assert abs(out[5]) < 1e-3 * max(row["hvac_heat_W"], 1.0)  # the plant's air loop closes the problem's equality
    return worst


@pytest.mark.parametrize("preset", ["paper", "realistic"])
def test_the_problems_step_is_the_plants_step(preset):
    """Same state and actuators: the CasADi step and Plant.step agree to 1e-6 (relative), on a sinusoidal
    and on a tabulated road, with the heater, the heat pump and regeneration in use (and, in the realistic
    preset, resistances that follow the cells' temperatures, a housing and cell halves at different temperatures)."""
    from aevtool.params import load_preset

    params = load_preset(preset)
    rng = np.random.default_rng(7)
    amb = Sinusoid(270.0, 5.0, 600.0, -math.pi / 2)
    assert _plant_and_step_agree(params, Sinusoid(0.0, -0.2, 4000.0), amb, rng) < 1e-6
    x = np.linspace(0, 10000, 41)
    table = Tabulated(x, 0.08 * np.sin(x / 900.0))
    assert _plant_and_step_agree(params, table, constant(262.0), rng) < 1e-6


def test_flat_road_optimum_is_the_constant_speed(params):
    """No thermal requirement, a flat road, a start at the mean speed the deadline needs and that speed as
    the lower bound: any speed above it would overshoot the distance, so the optimum holds it, with the road
    load as force and heater and heat pump off; its terminal energy is the closed form (F v / eta + P_aux) T.
    Without the lower bound it ends slower: the kinetic energy it gives back before the charger (coasting,
    regeneration) saves at most that energy divided by the drivetrain's efficiency."""
    T, v = 60.0, 25.0
    sc = Scenario(grade=0.0, ambient_K=268.0, initial=initial_state(v, 0.2, 300.0, 295.0),
                  destination_m=v * T - ARRIVAL_MARGIN_M, deadline_s=T, battery_window_K=None, cabin_comfort_K=None,
                  speed_min_mps=v, charge_on_arrival=False)  # its last node lies ARRIVAL_MARGIN_M past the charger
    sol = solve_optimal(params, sc, objective="terminal", tol=1e-9)
    speed = sol.states["speed_mps"]
    assert np.max(np.abs(speed - v)) < 1e-3
    force = resistive_force_N(params.vehicle, v, 0.0)
    np.testing.assert_allclose(sol.wheel_force_N, force, rtol=1e-3)
    assert np.all(sol.controls["heater_duty"] < 1e-6) and np.all(sol.controls["compressor_rpm"] < 0.01)
    closed = (force * v / params.vehicle.drivetrain_efficiency + params.auxiliary.power_W) * T
    assert sol.stats["terminal_J"] == pytest.approx(closed, rel=1e-4)
    # the chemical energy adds the cells' Joule heat and the RC branch's charge: more, by a few per mille
    assert sol.stats["terminal_J"] < sol.stats["chemical_J"] < 1.02 * sol.stats["terminal_J"]
    free = solve_optimal(params, sc.replace(speed_min_mps=0.0), objective="terminal", tol=1e-9)
    v_end = free.states["speed_mps"][-1]
    assert v_end < v - 1.0
    from aevtool.models.vehicle import kinetic_energy_J

    given_back = kinetic_energy_J(params.vehicle, v) - kinetic_energy_J(params.vehicle, v_end)
    saved = sol.stats["terminal_J"] - free.stats["terminal_J"]
    # each joule of kinetic energy given back replaces at most 1 / eta joules of traction from the pack
    assert 0.0 < saved < given_back / params.vehicle.drivetrain_efficiency


def _random_scenario(rng, params) -> Scenario:
    T = float(rng.uniform(120.0, 180.0))
    v0 = float(rng.uniform(24.0, 28.0))
    amb = float(rng.uniform(258.0, 275.0))
    return Scenario(grade=Sinusoid(0.0, float(rng.uniform(0.0, 0.06)), float(rng.uniform(1500.0, 4000.0))),
                    ambient_K=amb, initial=initial_state(v0, float(rng.uniform(0.18, 0.3)), float(rng.uniform(309.5, 311.5)),
                                                         float(rng.uniform(292.0, 294.0))),
                    destination_m=v0 * T * float(rng.uniform(0.97, 1.03)), deadline_s=T, warmup_s=30.0,
                    speed_min_mps=15.0, speed_max_mps=35.0, charge_on_arrival=False)


@pytest.fixture(scope="module")
def random_runs(params):
    rng = np.random.default_rng(2026)
    runs = []
    for _ in range(3):
        sc = _random_scenario(rng, params)
        results = {name: simulate(params, sc, make_strategy(name)) for name in CONTROLLERS}
        results["optimal"] = simulate(params, sc, make_strategy("optimal", guess=results["distance-preheat"]))
        runs.append((sc, results))
    return runs


@pytest.mark.slow
def test_the_optimum_is_never_worse_than_a_strategy(random_runs):
    """On random short trips (grade, ambient, SoC, deadline), the optimum's replay meets every requirement
    and no strategy that meets them draws less chemical energy from the cells."""
    for sc, results in random_runs:
        opt = results["optimal"].summary
        assert meets_requirements(opt), opt["notes"]
        e_opt = opt["energy_J"]["chemical"]
        for name in CONTROLLERS:
            s = results[name].summary
            if meets_requirements(s):
                assert e_opt <= s["energy_J"]["chemical"] * (1 + 1e-4), (name, e_opt, s["energy_J"]["chemical"])


@pytest.mark.slow
def test_the_comfort_limit_holds_in_every_record(params, random_runs):
    """No strategy's wheel force changes faster than Scenario.force_rate_max_Nps (the optimum and the MPC
    plan for it; the simulator limits any command beyond it)."""
    for sc, results in random_runs:
        limit = sc.force_rate_max_Nps * 1.0
        for name, r in results.items():
            f = r.timeseries["propulsion_force_N"].to_numpy()[:-1]
            assert np.max(np.abs(np.diff(f))) <= limit + 1e-6, name
            assert abs(f[0] - cruise_force_N(params, sc)) <= limit + 1e-6, name  # the trip starts cruising
            assert {"chemical", "total"} <= set(r.summary["energy_J"])


def test_the_simulator_limits_a_command_that_jumps(params):
    """A strategy that asks for a step in force gets a ramp of rate x dt, and the steps are counted."""
    from aevtool.sim.strategy import StrategyBase

    class Jumpy(StrategyBase):
        name = "jumpy"

        def command(self, state):
            f = 3000.0 if state.time_s >= 5 else 0.0
            return Command(f, state.coldest_cell_temp_K, state.cabin_temp_K)

    sc = Scenario(initial=initial_state(20.0, 0.5, 290.0, 290.0), max_time_s=20.0, battery_window_K=None,
                  cabin_comfort_K=None, charge_on_arrival=False)
    r = simulate(params, sc, Jumpy())
    f = r.timeseries["propulsion_force_N"].to_numpy()[:-1]
    np.testing.assert_allclose(f[5:12], [500, 1000, 1500, 2000, 2500, 3000, 3000])
    assert r.events["force_rate_limited"] == 5


def test_the_first_command_starts_from_the_force_that_holds_the_initial_speed(params):
    """The vehicle cruises before the trip: the road load at the initial speed and grade holds that speed
    (eq. 1 with zero acceleration), and the first command is held to it +- rate x dt."""
    from aevtool.models.vehicle import acceleration_mps2
    from aevtool.sim.strategy import StrategyBase

    class Brake(StrategyBase):
        name = "brake"

        def command(self, state):
            return Command(-5000.0, state.coldest_cell_temp_K, state.cabin_temp_K)

    sc = Scenario(initial=initial_state(25.0, 0.5, 290.0, 290.0), grade=constant(0.03), max_time_s=3.0,
                  battery_window_K=None, cabin_comfort_K=None, charge_on_arrival=False)
    cruise = cruise_force_N(params, sc)
    assert acceleration_mps2(params.vehicle, cruise, 25.0, 0.03) == pytest.approx(0.0, abs=1e-12)
    assert cruise > 0.03 * params.vehicle.mass_kg * params.vehicle.gravity_mps2  # the climb plus drag and rolling
    r = simulate(params, sc, Brake())
    f = r.timeseries["propulsion_force_N"].to_numpy()[:-1]
    np.testing.assert_allclose(f, cruise - 500.0 * np.arange(1, len(f) + 1))
    assert r.events["force_rate_limited"] == len(f)


def test_the_optimum_refuses_what_it_cannot_solve(params):
    with pytest.raises(OptimalControlError, match="destination and a deadline"):
        solve_optimal(params, Scenario())
    with pytest.raises(ValueError, match="objective"):
        solve_optimal(params, Scenario(destination_m=1000.0, deadline_s=50.0), objective="fastest")


def test_a_comparison_whose_optimum_cannot_be_computed_says_so_and_goes_on(params, tmp_path, monkeypatch):
    """IPOPT running out of time on a long trip must not cost the user the comparison: the optimum's row is
    left out, the comparison says why and has no gap to fill; asked for alone, the optimum still raises."""
    import aevtool.control.optimal.strategy as optimal_strategy
    from aevtool.studies.comparison import run_comparison
    from aevtool.studies.runner import run_strategies

    def out_of_time(*args, **kwargs):
        raise OptimalControlError("IPOPT ended with Maximum_WallTime_Exceeded after 12 iterations")

    monkeypatch.setattr(optimal_strategy, "solve_optimal", out_of_time)
    sc = Scenario(grade=constant(0.0), ambient_K=constant(268.0), destination_m=1500.0, deadline_s=70.0,
                  max_time_s=100.0, warmup_s=30.0, charge_on_arrival=False, command="test")
    results = run_comparison(params, sc, ["distance-preheat", "optimal"], tmp_path, "test")
    assert list(results) == ["distance-preheat"]
    text = (tmp_path / "comparison.md").read_text()
    assert "could not be computed (from distance-preheat's run: IPOPT ended with Maximum_WallTime_Exceeded" in text and "--no-optimal" in text
    assert "| n/a |" in text
    with pytest.raises(OptimalControlError, match="WallTime"):
        run_strategies(params, sc, ["optimal"])


@pytest.mark.slow
def test_an_optimum_that_fails_from_the_mpcs_run_starts_again_from_distance_preheats(params, tmp_path, monkeypatch,
                                                                                      capsys):
    """IPOPT starts from the MPC's run; where it does not converge from there it starts again from distance-preheat's,
    says so on the terminal, and the report names the run it started from."""
    import aevtool.control.optimal.strategy as optimal_strategy
    from aevtool.studies.comparison import run_comparison

    real, starts = optimal_strategy.solve_optimal, []

    def fails_from_the_mpc(params, scenario, dt, objective, guess=None):
        starts.append(guess.summary["strategy"])
        if guess.summary["strategy"] == "mpc":
            raise OptimalControlError("IPOPT ended with Maximum_Iterations_Exceeded after 500 iterations")
        return real(params, scenario, dt, objective, guess=guess)

    monkeypatch.setattr(optimal_strategy, "solve_optimal", fails_from_the_mpc)
    monkeypatch.setenv("AEVTOOL_NO_CACHE", "1")
    sc = Scenario(grade=0.0, ambient_K=268.0, initial=initial_state(25.0, 0.2, 300.0, 295.0),
                  destination_m=25.0 * 60.0 - ARRIVAL_MARGIN_M, deadline_s=60.0, battery_window_K=None,
                  cabin_comfort_K=None, charge_on_arrival=False, command="test")
    results = run_comparison(params, sc, ["distance-preheat", "mpc", "optimal"], tmp_path, "test")
    assert starts == ["mpc", "distance-preheat"] and "optimal" in results
    assert "no optimum from mpc's run" in capsys.readouterr().err
    assert "started from distance-preheat's run" in (tmp_path / "optimal" / "report.md").read_text()


def test_a_problem_ipopt_cannot_solve_is_kept_with_its_reason(params, monkeypatch):
    """IPOPT stopped by its iteration limit is the inputs' outcome, so the cache keeps the reason: the same
    problem again raises it at once, saying it was read from the cache; with the cache off it is tried again."""
    sc = Scenario(grade=constant(0.0), ambient_K=constant(268.0), destination_m=1500.0, deadline_s=70.0,
                  max_time_s=100.0, warmup_s=30.0, charge_on_arrival=False, command="test")
    with pytest.raises(OptimalControlError, match="Maximum_Iterations_Exceeded after 2 iterations") as first:
        solve_optimal(params, sc, max_iter=2)
    assert "optimum cache" not in str(first.value)
    with pytest.raises(OptimalControlError, match="after 2 iterations.*read from the optimum cache"):
        solve_optimal(params, sc, max_iter=2)
    monkeypatch.setenv("AEVTOOL_NO_CACHE", "1")
    with pytest.raises(OptimalControlError) as again:
        solve_optimal(params, sc, max_iter=2)
    assert "optimum cache" not in str(again.value)


def _tiny_trip():
    return Scenario(grade=constant(0.0), ambient_K=constant(268.0), destination_m=1500.0, deadline_s=70.0,
                    max_time_s=100.0, warmup_s=30.0, battery_window_K=None, charge_on_arrival=False, command="test")


@pytest.fixture(scope="module")
def cached_optimum(tmp_path_factory):
    """One optimum solved into a cache folder of its own: (solution, the entry's path, the folder)."""
    import os

    from aevtool.control.optimal import cache
    from aevtool.params import load_preset

    folder = tmp_path_factory.mktemp("optimum-cache")
    old = os.environ.get("AEVTOOL_CACHE_DIR")
    os.environ["AEVTOOL_CACHE_DIR"] = str(folder)
    try:
        sol = solve_optimal(load_preset("paper"), _tiny_trip())
        path = next(cache.cache_folder().glob("*.npz"))
    finally:
        if old is None:
            del os.environ["AEVTOOL_CACHE_DIR"]
        else:
            os.environ["AEVTOOL_CACHE_DIR"] = old
    return sol, path, folder


def _damaged(path, damage, out):
    """Copy the entry at `path` to `out` with one kind of damage."""
    import json

    from aevtool.control.optimal import cache

    with np.load(path, allow_pickle=False) as z:
        arrays = {name: z[name] for name in z.files}
    meta = json.loads(str(arrays["meta"]))

    def rewrite(arrays, meta, fix_checksum=True):
        if fix_checksum:
            meta["checksum"] = cache._checksum({k: v for k, v in arrays.items() if k != "meta"})
        arrays["meta"] = np.array(json.dumps(meta))
        with out.open("wb") as f:
            np.savez(f, **arrays)

    if damage == "five samples":
        rewrite({k: (v[:5] if k != "meta" else v) for k, v in arrays.items()}, meta)
    elif damage == "truncated":
        out.write_bytes(path.read_bytes()[:300])
    elif damage == "empty":
        out.write_bytes(b"")
    elif damage == "not finite":
        arrays["y_speed_mps"] = arrays["y_speed_mps"].copy()
        arrays["y_speed_mps"][3] = np.nan
        rewrite(arrays, meta)
    elif damage == "short of the charger":
        arrays["y_position_m"] = arrays["y_position_m"] * 0.5
        rewrite(arrays, meta)
    elif damage == "checksum":
        arrays["o_chemical_W"] = arrays["o_chemical_W"] * 0.5
        rewrite(arrays, meta, fix_checksum=False)
    else:
        meta["key"] = "0" * 64
        rewrite(arrays, meta)


@pytest.mark.parametrize("damage", ["five samples", "truncated", "empty", "not finite", "short of the charger",
                                    "checksum", "other key"])
def test_a_cached_optimum_that_is_not_what_it_claims_is_ignored(cached_optimum, damage, capsys, tmp_path, monkeypatch):
    """An entry whose arrays are too short, not finite or end short of the charger, whose checksum or key does not
    match, or that cannot be read at all (truncated, empty) is not returned: one line names the file and why; the
    intact entry is returned whole."""
    from aevtool.control.optimal import cache

    sol, path, _ = cached_optimum
    monkeypatch.setenv("AEVTOOL_CACHE_DIR", str(tmp_path))
    cache.cache_folder().mkdir(parents=True)
    key, n, goal = path.stem, len(sol.time_s) - 1, _tiny_trip().destination_m
    _damaged(path, damage, cache.cache_folder() / path.name)
    capsys.readouterr()
    assert cache.load(key, steps=n, destination_m=goal) is None
    err = capsys.readouterr().err
    assert f"the cached optimum {path.name} is ignored" in err and err.count("\n") == 1, err
    (cache.cache_folder() / path.name).write_bytes(path.read_bytes())
    hit = cache.load(key, steps=n, destination_m=goal)
    assert hit["stats"]["cached"] and np.array_equal(hit["states"]["position_m"], sol.states["position_m"])


def test_a_broken_cached_optimum_is_solved_again(cached_optimum, params, tmp_path, monkeypatch, capsys):
    """A truncated entry costs a solve, not the run: the optimum is solved again, to the same numbers, and its new
    entry reads back whole."""
    sol, path, _ = cached_optimum
    monkeypatch.setenv("AEVTOOL_CACHE_DIR", str(tmp_path))
    from aevtool.control.optimal import cache

    cache.cache_folder().mkdir(parents=True)
    _damaged(path, "truncated", cache.cache_folder() / path.name)
    again = solve_optimal(params, _tiny_trip())
    assert not again.stats["cached"] and "is ignored" in capsys.readouterr().err
    np.testing.assert_allclose(again.states["position_m"], sol.states["position_m"], rtol=1e-9)
    assert solve_optimal(params, _tiny_trip()).stats["cached"]


def test_two_processes_writing_one_key_leave_one_whole_entry(cached_optimum, tmp_path, monkeypatch):
    """Entries are written to a temporary name and renamed: two processes storing the same key at once leave the
    whole entry of one of them, which reads back and passes every check."""
    import multiprocessing

    from aevtool.control.optimal import cache

    sol, path, _ = cached_optimum
    monkeypatch.setenv("AEVTOOL_CACHE_DIR", str(tmp_path))
    key = path.stem
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=lambda: [cache.store(key, sol) for _ in range(20)]) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    assert all(p.exitcode == 0 for p in procs)
    hit = cache.load(key, steps=len(sol.time_s) - 1, destination_m=_tiny_trip().destination_m)
    assert hit is not None and hit["stats"]["cached"]
    assert not list(cache.cache_folder().glob(".*tmp*")) and not list(cache.cache_folder().glob("*.tmp"))
