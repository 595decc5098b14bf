"""The stop planner: its charge table is the charging model's own time, and its dynamic programme finds what trying
every subset of the chargers with every SoC target finds."""
import itertools
import math

import numpy as np
import pytest

from aevtool.sim.charge import charge
from aevtool.sim.plant import initial_state
from aevtool.studies.trip_plan import (
    DETOUR_SPEED_MPS,
    Station,
    brute_force_stops,
    charge_table,
    PackEnergy,
    final_soc,
    plan_stops,
)

AMBIENT_K = 263.15
DEPARTURES = (0.4, 0.5, 0.6, 0.7, 0.8)
ARRIVALS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)


@pytest.fixture(scope="module")
def table(realistic):
    return charge_table(realistic, (50.0, 150.0), (263.15, 283.15, 298.15), ARRIVALS, DEPARTURES, AMBIENT_K)


def test_the_table_is_the_charging_models_time(table, realistic):
    """A tabulated node equals a charge run directly; a warm pack charges faster than a cold one, a bigger charger no
    slower, and a charge to a higher SoC takes longer."""
    run = charge(realistic, initial_state(0.0, 0.2, 283.15, AMBIENT_K), AMBIENT_K, target_soc=0.6, charger_W=150e3,
                 dt=10.0)
    assert table.charge_s(150.0, 283.15, 0.2, 0.6) == pytest.approx(run.summary["duration_s"], abs=10.0)
    assert table.charge_s(150.0, 298.15, 0.2, 0.8) < table.charge_s(150.0, 263.15, 0.2, 0.8)
    assert table.charge_s(150.0, 283.15, 0.1, 0.7) <= table.charge_s(50.0, 283.15, 0.1, 0.7)
    assert table.charge_s(50.0, 283.15, 0.1, 0.5) < table.charge_s(50.0, 283.15, 0.1, 0.6)
    # between the nodes: linear in the arrival SoC
    mid = table.charge_s(50.0, 283.15, 0.15, 0.6)
    assert mid == pytest.approx(0.5 * (table.charge_s(50.0, 283.15, 0.1, 0.6) + table.charge_s(50.0, 283.15, 0.2, 0.6)))
    assert table.charge_s(50.0, 283.15, 0.6, 0.6) == 0.0 and math.isinf(table.charge_s(50.0, 283.15, 0.7, 0.6))
    with pytest.raises(ValueError, match="holds the powers"):
        table.charge_s(100.0, 283.15, 0.2, 0.6)


def trip():
    """A 420 km trip past six chargers; 190 Wh/km on the flat, 240 Wh/km over a 100 km climb from km 200."""
    stations = [Station("A", 60e3, 50.0, 400.0), Station("B", 130e3, 150.0, 2400.0), Station("C", 180e3, 50.0, 0.0),
                Station("D", 250e3, 150.0, 800.0), Station("E", 310e3, 150.0, 3000.0), Station("F", 370e3, 50.0, 200.0)]

    def energy_J_at(x):
        flat, climb = 190.0 * 3.6, 240.0 * 3.6   # J/m
        return flat * min(x, 200e3) + climb * min(max(x - 200e3, 0.0), 100e3) + flat * max(x - 300e3, 0.0)

    return stations, 420e3, energy_J_at


def temps(station):
    return 283.15 if station.power_kW > 100 else 268.15


def every_plan(stations, length_m, energy_J_at, pack_J, start_soc, table, arrival_temp_K, reserve=0.10,
               heating_J=None):
    """The least stop time over every subset of the stations with every grid SoC at each, and at the last also the
    SoC the rest needs: enumerated, nothing set aside (what brute_force_stops prunes, checked), at `pack_J` J per
    unit of SoC."""
    grid, per_m = table.departure_socs, energy_J_at(length_m) / length_m
    best = math.inf
    for k in range(len(stations) + 1):
        for subset in itertools.combinations(sorted(stations, key=lambda s: s.position_m), k):
            need = final_soc(subset[-1], length_m, energy_J_at, pack_J, per_m, reserve) if k else math.inf
            last = (need,) if need <= grid[-1] and need not in grid else ()
            for deps in itertools.product(*([grid] * (k - 1) + ([grid + last] if k else []))):
                soc, pos, cost = start_soc, 0.0, 0.0
                for s, dep in zip(subset, deps):
                    used = energy_J_at(s.position_m) - energy_J_at(pos) + 0.5 * s.detour_m * per_m \
                        + (heating_J(s) if heating_J else 0.0)
                    a = soc - used / pack_J
                    if a < reserve - 1e-12 or dep <= a:
                        cost = math.inf
                        break
                    cost += table.charge_s(s.power_kW, arrival_temp_K(s), a, dep) + s.detour_m / DETOUR_SPEED_MPS
                    soc, pos = dep - 0.5 * s.detour_m * per_m / pack_J, s.position_m
                if soc - (energy_J_at(length_m) - energy_J_at(pos)) / pack_J >= reserve - 1e-12:
                    best = min(best, cost)
    return best


@pytest.mark.slow
def test_the_planner_finds_what_brute_force_finds(table):
    """Every subset of the six chargers with every SoC target at each: the dynamic programme's stop time equals the
    best of them, found by the search that merges no states and by enumerating every plan, and its plan keeps the
    reserve."""
    stations, length, energy = trip()
    pack = 75e3 * 3600.0
    for start in (0.9, 0.6):
        dp = plan_stops(stations, length, energy, pack, start, table, temps)
        bf = brute_force_stops(stations, length, energy, pack, start, table, temps)
        assert dp.feasible and bf.feasible
        assert dp.stop_time_s == pytest.approx(bf.stop_time_s, rel=0.01)
        assert bf.stop_time_s == pytest.approx(every_plan(stations, length, energy, pack, start, table, temps), rel=1e-9)
        assert [s.station.name for s in dp.stops] == [s.station.name for s in bf.stops]
        assert all(s.arrival_soc >= 0.10 - 1e-9 for s in dp.stops) and dp.arrival_soc >= 0.10 - 1e-9
        # the plan's own bookkeeping: charge times from the table, detours at the detour speed
        assert dp.charge_s == pytest.approx(sum(table.charge_s(s.station.power_kW, temps(s.station), s.arrival_soc,
                                                               s.departure_soc) for s in dp.stops))
        assert dp.detour_s == pytest.approx(sum(s.station.detour_m for s in dp.stops) / DETOUR_SPEED_MPS)
    assert not plan_stops(stations, length, energy, pack, 0.2, table, temps).feasible   # A is beyond reach at 20 %
    # heating the pack on the way to each stop takes SoC: the same plans, found alike
    heat = lambda s: 0.04 * pack if s.power_kW > 100 else 0.0   # noqa: E731
    dp = plan_stops(stations, length, energy, pack, 0.9, table, temps, heating_J=heat)
    bf = brute_force_stops(stations, length, energy, pack, 0.9, table, temps, heating_J=heat)
    assert dp.stop_time_s == pytest.approx(bf.stop_time_s, rel=0.01) and dp.stop_time_s > 0
    assert bf.stop_time_s == pytest.approx(every_plan(stations, length, energy, pack, 0.9, table, temps, heating_J=heat),
                                           rel=1e-9)
    assert all(s.arrival_soc >= 0.10 - 1e-9 for s in dp.stops)


@pytest.mark.slow
def test_on_the_shipped_trip_the_planner_finds_what_brute_force_finds(realistic):
    """The shipped winter trip (I-91, 462 km, 43 chargers) from SoC 0.5 at its cold day, at 200 Wh/km: every subset
    of its chargers with every SoC target at each (brute_force_stops) against the dynamic programme, on the pack's own
    energy per SoC, the pack soaked at ambient and pre-heated on the way for 1.5 kWh: the same stops and door-to-door
    time."""
    from dataclasses import replace

    from aevtool.route.store import default_routes_dir, read_route
    from aevtool.studies.trip import DEFAULT_AMBIENT_K, PLAN_DEPARTURES, power_class_kW, route_stations, trip_charge_table

    df, meta = read_route(default_routes_dir(None, "i91-winter"), "i91-winter")
    stations = [replace(s, power_kW=power_class_kW(s.power_kW)) for s in route_stations(meta)]
    length, per_m, pack = float(df["distance_m"].iloc[-1]), 200.0 * 3.6, PackEnergy.of_battery(realistic.battery)
    assert len(stations) == 43 and length > 450e3
    table = trip_charge_table(realistic, stations, DEFAULT_AMBIENT_K)
    driving_s = length / 29.06
    warm = float(realistic.charging.preheat_to_K)
    for temp, heat in ((lambda s: DEFAULT_AMBIENT_K, None), (lambda s: warm, lambda s: 1.5 * 3.6e6)):
        args = (stations, length, lambda x: per_m * x, pack, 0.5, table, temp)
        dp = plan_stops(*args, departure_socs=PLAN_DEPARTURES, heating_J=heat)
        bf = brute_force_stops(*args, departure_socs=PLAN_DEPARTURES, heating_J=heat)
        assert dp.feasible and len(dp.stops) >= 2
        assert driving_s + dp.stop_time_s == pytest.approx(driving_s + bf.stop_time_s, rel=0.01)
        assert dp.stop_time_s == pytest.approx(bf.stop_time_s, rel=1e-9)
        assert [s.station.name for s in dp.stops] == [s.station.name for s in bf.stops]


def test_the_last_stop_charges_to_what_the_rest_needs(table):
    """A departure SoC between the table's is read linearly between its neighbours, and the last stop of a plan
    leaves with what the rest of the trip needs plus the reserve: the destination is reached at the reserve."""
    t_lo, t_hi = table.charge_s(150.0, 283.15, 0.2, 0.5), table.charge_s(150.0, 283.15, 0.2, 0.6)
    assert table.charge_s(150.0, 283.15, 0.2, 0.55) == pytest.approx(0.5 * (t_lo + t_hi))
    # below the table's lowest departure SoC: from the arrival's zero to the time to that one
    assert table.charge_s(150.0, 283.15, 0.2, 0.3) == pytest.approx(0.5 * table.charge_s(150.0, 283.15, 0.2, 0.4))
    stations, length, energy = trip()
    plan = plan_stops(stations, length, energy, 75e3 * 3600.0, 0.6, table, temps)
    assert plan.arrival_soc == pytest.approx(0.10) and plan.stops[-1].departure_soc not in table.departure_socs
    assert plan.stop_time_s < plan_stops(stations, length, energy, 75e3 * 3600.0, 0.6, table, temps,
                                         last_to_need=False).stop_time_s


def test_a_trip_within_reach_stops_nowhere_and_energy_adds_up(table):
    stations, _, energy = trip()
    pack = 75e3 * 3600.0
    plan = plan_stops(stations, 150e3, energy, pack, 0.9, table, temps)
    assert plan.stops == [] and plan.stop_time_s == 0.0
    assert plan.arrival_soc == pytest.approx(0.9 - energy(150e3) / pack)
    assert np.isclose(plan.arrival_soc, 0.9 - 190.0 * 150 / 75e3)


def test_the_soc_a_joule_takes_is_the_cells_own(realistic):
    """The pack's energy per SoC is its capacity times its OCV: a kWh takes more SoC low in the range than high,
    spending and charging back are inverse, the whole curve holds the pack's chemical energy, and a linear pack is
    the old constant."""
    from aevtool.models.battery import chemical_energy_J

    pack = PackEnergy.of_battery(realistic.battery)
    kWh = 3.6e6
    low, high = 0.3 - pack.after(0.3, 5 * kWh), 0.9 - pack.after(0.9, 5 * kWh)
    assert low > high > 0
    assert low == pytest.approx(0.3 - pack.after(0.3, chemical_energy_J(realistic.battery, 0.3 - low, 0.3)), abs=1e-4)
    assert pack.before(pack.after(0.55, 7 * kWh), 7 * kWh) == pytest.approx(0.55)
    assert pack.energy_J[-1] == pytest.approx(chemical_energy_J(realistic.battery, 0.0, 1.0))
    flat = PackEnergy.linear(75e3 * 3600.0)
    assert flat.after(0.5, 7.5 * kWh) == pytest.approx(0.4) and flat.before(0.1, 7.5 * kWh) == pytest.approx(0.2)
    assert pack.least_soc(0.6, 0.2) <= 0.4 and flat.least_soc(0.6, 0.2) == pytest.approx(0.4)
