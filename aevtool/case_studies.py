"""The paper's scenarios (section V), stated once so the CLI, the scripts and the tests agree.

Case study 1 leaves the grade and ambient periods and the speed bounds open (paper-notes item 5):
* grade(x) = -0.20 sin(2 pi x / L), L = destination / 4: the trip starts downhill (the paper's
  speed rises on the first 0-80 s; L/2 = 2.17 km takes 75 s at 65 mph) and four whole periods make
  start and charger the same altitude, so no strategy gains or loses potential energy;
* ambient(t) = 273 - 5 cos(2 pi t / 600 s): one period over the paper's 600 s, 268 K at the start;
* speed bounds 60-75 mph: the mean the deadline needs (10.8 mi / 600 s = 64.8 mph) lies inside them,
  so the deadline, the bounds and the paper's 65 mph start are jointly feasible;
* cabin comfort 293.15-297.15 K (20-24 C) from 300 s on (the paper's cabin is at its request within 300 s).
"""
from __future__ import annotations

import math

from .plant import initial_state
from .profiles import Sinusoid
from .scenario import Scenario

MPH_TO_MPS = 0.44704
MILE_M = 1609.344
BATTERY_WINDOW_K = (313.15, 315.15)
COMFORT_K = (293.15, 297.15)
WARMUP_S = 300.0


def case_study_1() -> Scenario:
    destination = 10.8 * MILE_M
    period = destination / 4.0
    return Scenario(
        name="case-study-1",
        command="case-study 1",
        grade=Sinusoid(0.0, -0.20, period),
        ambient_K=Sinusoid(273.0, 5.0, 600.0, -math.pi / 2),
        initial=initial_state(65 * MPH_TO_MPS, 0.2, 293.0, 278.0),
        destination_m=destination,
        deadline_s=600.0,
        battery_window_K=BATTERY_WINDOW_K,
        cabin_comfort_K=COMFORT_K,
        warmup_s=WARMUP_S,
        speed_min_mps=60 * MPH_TO_MPS,
        speed_max_mps=75 * MPH_TO_MPS,
        max_time_s=900.0,
        info={"grade_period_m": period, "ambient_period_s": 600.0,
              "speed_bounds_mph": [60, 75], "charger_distance_mi": 10.8},
    )


CASE_1_INTRO = """Scenario (paper section V-A): sinusoidal grade between -20 % and +20 %, ambient between 268 K and
278 K, 600 s, start at 65 mph with SoC 0.2, battery 293 K and cabin 278 K; the charger is 10.8 mi
(17.38 km) away and the battery must be within 313.15-315.15 K on arrival.

What the paper leaves open, and what is used here (paper-notes item 5):
* grade(x) = -0.20 sin(2 pi x / 4345 m): four whole periods over the trip, starting downhill (the
  paper's speed rises over its first 0-80 s), start and charger at the same altitude;
* ambient(t) = 273 - 5 cos(2 pi t / 600 s): one period over the 600 s, coldest at the start;
* speed bounds 60-75 mph: the deadline needs a mean of 64.8 mph, so the paper's narrative of holding
  the minimum speed for most of the trip cannot hold with any minimum above 64.8 mph; 60-75 mph keeps
  the 65 mph start, the deadline and the bounds jointly feasible;
* cabin comfort 293.15-297.15 K from 300 s on (the paper's cabin reaches its request within 300 s).
"""


def case_study_1_headline(results: dict) -> str:
    """The paper's headline numbers beside ours (MPC run), each difference explained."""
    from .report import fmt, run_metrics, table
    from .runner import meets_requirements

    if "mpc" not in results:
        return ""
    r = results["mpc"]
    m = run_metrics(r.timeseries, r.summary)
    f = lambda v, d=3: "n/a" if v is None else f"{v:.{d}g}"  # noqa: E731
    rows = [
        ["battery at target", "within 170 s", f"enters the window at {f(m['battery_in_window_s'], 4)} s "
         f"(heater on from {f(m['heater_start_s'], 4)} s)",
         "The MPC minimises energy, so it heats as late as it can: the battery loses heat at "
         "h A (T - T_amb) and every second spent warm costs energy. The paper's per-cell thermal numbers at "
         "pack scale need 7.4 MJ to lift 5600 cells by 20 K; the 32.4 kW pack heater (4 ohm, 90 A) needs "
         "about 300 s for that against the pack's 297 W/K loss, so 170 s is out of reach with consistent "
         "units (paper-notes item 4) and would in any case waste energy."],
        ["cabin at its request", "within 300 s", f"enters the comfort band at {f(m['cabin_in_band_s'], 4)} s",
         "The comfort band is required from 300 s on; with the air-only cabin of eq. (3) (time constant "
         "about 30 s) the MPC starts heating shortly before."],
        ["propulsion peak", "about 1.8e5 W", f"{f(m['propulsion_peak_W'])} W",
         "Holding 60-75 mph on a 20 % climb needs about 1.1e5 W at the wheels (1800 kg x 9.81 x 0.196 x "
         "28 m/s plus drag and rolling) and 1.3e5 W at the pack; the paper's 1.8e5 W implies faster climbing "
         "or a lower drivetrain efficiency than the 0.90 used here."],
        ["HVAC peak", "about 4 kW", f"{f(m['hvac_peak_W'])} W",
         "The compressor's battery power at 8000 rpm and 268 K is about 3 kW with the 33 cm^3 compressor "
         "assumed here (docs/parameters.md); the paper gives no compressor size."],
        ["battery heating vs HVAC", "two orders below", f"heater peak {f(m['heater_peak_W'])} W, "
         f"{f(m['heater_peak_W'] / max(m['hvac_peak_W'], 1.0), 2)} x the HVAC peak",
         "Two orders below holds for one cell (a few watts), not for the 5600-cell pack; powers here are "
         "pack level throughout (paper-notes item 4)."],
        ["speed on the first downhill", "65 -> about 68.5 mph in 0-80 s",
         f"up to {f(m['speed_max_first_80s_mph'])} mph", "Downhill the MPC recovers what regeneration allows "
         "(80 kW at the pack) and lets the rest raise the speed within the 75 mph bound."],
        ["speed range", "down to the minimum on climbs, about 70 mph on the second downhill",
         f"{f(m['speed_min_mph'])}-{f(m['speed_max_mph'])} mph, mean {f(m['speed_mean_mph'])} mph",
         "The deadline forces a mean of 64.8 mph, so the speed can sit at the minimum only on part of the trip."],
        ["destination, window, cabin", "all met", f"reached: {fmt(r.summary['reached'])}, battery ready: "
         f"{fmt(r.summary['battery_ready'])} ({r.summary['final_battery_temp_K']:.2f} K), comfort violation "
         f"{f(r.summary['cabin_comfort_violation_Ks'])} K s", "" if meets_requirements(r.summary) else
         "see the run's notes"],
    ]
    return "## The paper's headline numbers and ours\n\n" + table(["quantity", "paper", "aevtool (MPC)", "why they differ"], rows)


STUDIES = {"1": (case_study_1, CASE_1_INTRO, case_study_1_headline)}
