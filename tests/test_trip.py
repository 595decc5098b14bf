"""A trip of several charging stops, driven leg by leg: every strategy reaches the destination above its reserve,
the legs and charges add up, the charges take at least the energy they store, and `aevtool trip` writes its outputs
and refuses bad requests by name."""
import json

import numpy as np
import pandas as pd
import pytest

from aevtool import cli
from aevtool.models.battery import chemical_energy_J
from aevtool.control.baselines import NAV_PREHEAT_LEAD_S
from aevtool.studies.trip import (
    DRIFT_SOC,
    FEWEST_STOPS_SOC,
    LegPlan,
    drive_trip,
    power_class_kW,
    trip_charge_table,
)
from aevtool.studies.trip_plan import PackEnergy, Station

AMBIENT_K = 263.15
LIMIT_MPS = 29.0576   # 65 mph


def flat_route(km: float = 120.0) -> pd.DataFrame:
    x = np.arange(0.0, km * 1e3 + 1.0, 100.0)
    return pd.DataFrame({"distance_m": x, "grade": 0.0, "speed_limit_mps": LIMIT_MPS})


STATIONS = [Station("A", 40e3, 150.0, 1000.0), Station("B", 80e3, 50.0, 200.0)]


def test_a_charger_is_read_at_its_power_class():
    assert [power_class_kW(p) for p in (50, 62, 184, 250, 400, 30)] == [50.0, 50.0, 150.0, 250.0, 350.0, 50.0]


@pytest.mark.slow
def test_every_strategy_reaches_the_destination_above_its_reserve_and_its_books_add_up(realistic):
    """120 km at -10 C from SoC 0.3 past a 150 kW and a 50 kW charger: every strategy stops, arrives everywhere at
    or above the 10 % reserve, and its door-to-door time is its driving, charging and detours; each charge starts at
    the leg's arrival SoC and draws from the grid at least the chemical energy it stores; the MPC's joint plan is no
    slower than planner + nav-preheat."""
    route = flat_route()
    table = trip_charge_table(realistic, STATIONS, AMBIENT_K)
    pack, last_arrival = {}, {}
    for name in ("mpc", "nav-preheat", "charger-heat", "fewest-stops"):
        r = drive_trip(realistic, route, STATIONS, name, AMBIENT_K, 0.3, table=table)
        t = r.totals
        assert r.legs[-1].end_m == pytest.approx(120e3) and r.legs[-1].stop is None
        assert t["stops"] >= 1 and t["lowest_arrival_soc"] >= 0.10, (name, t)
        assert t["door_to_door_s"] == pytest.approx(t["driving_s"] + t["charging_s"] + t["detour_s"])
        ts = r.timeseries
        assert ts["trip_time_s"].is_monotonic_increasing and ts["position_m"].is_monotonic_increasing
        assert ts["trip_time_s"].iloc[-1] == pytest.approx(t["door_to_door_s"], abs=2.0)
        for leg in r.legs[:-1]:
            assert leg.departure_soc > leg.arrival_soc
            assert leg.grid_J >= chemical_energy_J(realistic.battery, leg.arrival_soc, leg.departure_soc)
            if name == "fewest-stops":
                assert leg.departure_soc >= FEWEST_STOPS_SOC - 1e-6
        pack[name] = t
        if name != "fewest-stops":
            last_arrival[name] = r.legs[-1].arrival_soc
    assert pack["fewest-stops"]["stops"] <= min(v["stops"] for v in pack.values())
    # door to door, the MPC's joint plan is no slower than the planner with the car's rule, nor than fewest stops
    assert pack["mpc"]["door_to_door_s"] <= pack["nav-preheat"]["door_to_door_s"] <= pack["fewest-stops"]["door_to_door_s"]
    # the last stop charges to what the rest needs plus the reserve, on the consumption met: the end near the reserve
    assert all(0.10 <= r < 0.13 for r in last_arrival.values()), last_arrival


def test_a_leg_strays_from_its_plan_where_its_soc_leaves_the_plans_by_more_than_the_bound():
    """The plan's SoC falls at the planner's consumption, and by the heat and detour it foresaw over the lead time
    before the charger: a leg on it keeps to it; one that loses 0.03 more SoC from km 30 strays there; one that
    strays only in its first or last 5 km keeps to it."""
    pack_J, per_m = 75e3 * 3600.0, 200.0 * 3.6
    x = np.arange(0.0, 80e3 + 1.0, 100.0)
    lead_m = NAV_PREHEAT_LEAD_S * 25.0
    extra = 0.02                                   # heat foreseen on the way, SoC
    on_plan = 0.6 - per_m * x / pack_J - extra * np.clip((x - (80e3 - lead_m)) / lead_m, 0.0, 1.0)
    leg = LegPlan(0.0, 80e3, 0.6, on_plan[-1], per_m, PackEnergy.linear(pack_J), 25.0)
    assert leg.soc_at(x) == pytest.approx(on_plan)

    def first(soc):   # where a leg with this SoC strays first, or None
        off = leg.strays(x, soc)
        return int(np.argmax(off)) if off.any() else None

    assert first(on_plan) is None
    climb = on_plan - 0.03 * np.clip((x - 30e3) / 5e3, 0.0, 1.0)    # 0.03 more over km 30-35
    k = first(climb)
    assert k is not None and 30e3 < x[k] < 35e3 and abs(climb[k] - on_plan[k]) > DRIFT_SOC
    assert first(on_plan - 0.05 * (x > 76e3)) is None and first(on_plan - 0.05 * (x < 4e3)) is None
    assert leg.strays(32e3, on_plan[320] - 0.021) and not leg.strays(32e3, on_plan[320] - 0.019)
    assert not leg.strays(3e3, on_plan[30] - 0.05)


@pytest.mark.slow
def test_a_climb_the_planner_did_not_foresee_is_planned_again_on_the_way(realistic):
    """The planner reads the consumption met so far (flat here) and a 3 % climb over km 50-75 takes about 0.05 SoC
    more: planner + nav-preheat plans again on the way, once the SoC strays below the plan's on the climb (and again
    wherever it strays, the climb in its consumption since), and stops at the next charger, arriving everywhere above
    its reserve; its books still add up."""
    route = flat_route()
    route["grade"] = np.where((route.distance_m > 50e3) & (route.distance_m < 75e3), 0.03, 0.0)
    r = drive_trip(realistic, route, STATIONS, "nav-preheat", AMBIENT_K, 0.3)
    again = [leg for leg in r.legs if leg.replanned]
    assert any(50e3 < leg.end_m < 75e3 and leg.arrival_soc < leg.planned_soc - DRIFT_SOC + 1e-3 for leg in again)
    assert all(leg.stop is None and leg.charge_s == 0.0 and abs(leg.arrival_soc - leg.planned_soc) > DRIFT_SOC
               for leg in again)
    assert [leg.stop.name for leg in r.legs if leg.stop] == ["A", "B"]
    t = r.totals
    assert t["lowest_arrival_soc"] >= 0.10 and not r.notes
    assert t["door_to_door_s"] == pytest.approx(t["driving_s"] + t["charging_s"] + t["detour_s"])
    assert r.legs[-1].end_m == pytest.approx(120e3) and r.timeseries["position_m"].is_monotonic_increasing


def test_the_command_lines_defaults_are_the_apis():
    """`aevtool trip` keeps its own copies of aev.trip's defaults (so that --help imports nothing heavy): the same."""
    from aevtool.cli import build_parser
    from aevtool.studies import trip
    from aevtool.studies.trip_plan import DEFAULT_RESERVE

    a = build_parser().parse_args(["trip"])
    assert (a.route, a.ambient, a.soc, a.reserve, a.trip_time_value, a.strategies.split(",")) == (
        trip.DEFAULT_ROUTE, trip.DEFAULT_AMBIENT_K, trip.DEFAULT_START_SOC, DEFAULT_RESERVE, trip.DEFAULT_TIME_VALUE_KW,
        list(trip.TRIP_STRATEGIES))


def test_trip_refuses_what_it_cannot_do_by_name(capsys):
    assert cli.main(["trip", "--strategies", "mpc,teleport"]) == 2
    assert "'teleport' is not one of mpc, nav-preheat, charger-heat, fewest-stops" in capsys.readouterr().err
    assert cli.main(["trip", "--soc", "0.05"]) == 2
    assert "--soc 0.05: give a SoC above the reserve 0.1" in capsys.readouterr().err
    assert cli.main(["trip", "--route", "high-peaks-byway"]) == 2
    assert "has no chargers of known power recorded: run `aevtool route chargers high-peaks-byway`" in capsys.readouterr().err


@pytest.mark.slow
def test_trip_writes_its_outputs_on_a_route_of_ones_own(tmp_path, capsys):
    """A route imported flat, its chargers from a CSV, and `aevtool trip` on it: trip.json (its schema and each
    strategy's totals), legs.csv, timeseries.csv, report.md and the figure."""
    lat = 44.1 + np.arange(0, 601) * 100.0 / 111_100.0
    pts = tmp_path / "p.csv"
    pd.DataFrame({"lat": lat, "lon": -72.3}).to_csv(pts, index=False)
    chargers = tmp_path / "c.csv"
    chargers.write_text("name,lat,lon,power_kW\n"
                        f"Mid,{44.1 + 30e3 / 111_100.0},-72.3,150\nLate,{44.1 + 45e3 / 111_100.0},-72.3,50\n")
    routes = tmp_path / "routes"
    assert cli.main(["-q", "route", "--routes-dir", str(routes), "import", "r", str(pts), "--elevation", "none",
                     "--speed-limit-mph", "65", "--spacing", "100"]) == 0
    assert cli.main(["-q", "route", "--routes-dir", str(routes), "chargers", "r", "--csv", str(chargers)]) == 0
    out = tmp_path / "o"
    args = ["-q", "trip", "--route", "r", "--routes-dir", str(routes), "--preset", "realistic", "--soc", "0.2",
            "--strategies", "nav-preheat,charger-heat", "--out", str(out)]
    assert cli.main(args) == 0
    printed = capsys.readouterr().out
    assert "nav-preheat:" in printed and "charger-heat:" in printed and "min door to door" in printed
    s = json.loads((out / "trip.json").read_text())
    assert s["schema"] == 1 and s["command"] == "trip" and s["route"] == "r" and set(s["strategies"]) == {
        "nav-preheat", "charger-heat"}
    assert all(v["lowest_arrival_soc"] >= 0.1 for v in s["strategies"].values())
    legs = pd.read_csv(out / "legs.csv")
    assert set(legs.strategy) == {"nav-preheat", "charger-heat"} and (legs.groupby("strategy").end_km.max() > 59).all()
    from test_output import _documented_keys   # the keys docs/output-contract.md lists

    from aevtool.studies.trip_study import LEG_COLUMNS

    assert set(s) | set(s["strategies"]["nav-preheat"]) == set(_documented_keys("trip:"))
    assert list(legs.columns) == LEG_COLUMNS
    assert list(pd.read_csv(out / "timeseries.csv").columns) == ["trip_time_s", "position_m", "soc",
                                                                "battery_coldest_temp_K", "cabin_temp_K", "charging",
                                                                "strategy"]
    assert (out / "figures" / "trip.png").stat().st_size > 10_000 and "## Headline" in (out / "report.md").read_text()
    assert "flat (grade 0 throughout)" in (out / "report.md").read_text()
