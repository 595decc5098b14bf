"""The study commands: case-study (and its uncertainty study), pareto, charge, trip, drive-cycle, tune, sweep, validate."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from .args import AMBIENT_RANGE_K, STRATEGY_NAMES, number, out_folder, parameter_setting, temperature, with_settings


def study_params(args):
    """The preset, the case study, and the preset with the study's own defaults and the command line's changes."""
    from aevtool.params import load_preset
    from aevtool.studies.case_studies import study

    params = load_preset(args.preset)
    st = study(args.number, args.routes_dir, args.paper_window, params)
    for section, changes in st.defaults.items():
        if section == "mpc" and getattr(args, "time_value", None) is not None:
            continue  # the command line's value of time wins
        params = params.replace(**{section: changes})
    return st, command_line_params(params, args)


def uncertainty(args) -> int:
    from aevtool.studies.uncertainty import run_uncertainty

    if args.number != "3":
        raise ValueError(f"--uncertainty applies to case study 3 (the pre-heating answer), not {args.number}")
    given = [f"--{k.replace('_', '-')}" for k in ("strategy", "time_value", "charger_kW", "target_soc", "set")
             if getattr(args, k)]
    if given:
        raise ValueError(f"--uncertainty runs case study 3 as it is: {', '.join(given)} cannot go with it")
    args.out = args.out or str(out_folder(args, "case-study-3-uncertainty"))
    info = run_uncertainty(args.preset, int(args.uncertainty), Path(args.out), workers=args.workers,
                           scheduler=args.scheduler, resume=args.resume)
    from aevtool.studies.uncertainty import OUTCOMES

    for key, label in OUTCOMES.items():
        b = info["bands"].get(key)
        if b:
            print(f"{label}: median {b['median']:+.2f}, 5-95 % {b['p5']:+.2f} to {b['p95']:+.2f}")
    print(f"the MPC leaves no later than nav-preheat in {100 * info['mpc_no_later_share']:.0f} %, on less pack energy "
          f"in {100 * info['mpc_less_energy_share']:.0f} %, both in {100 * info['mpc_dominates_share']:.0f} % of "
          f"{info['cases_complete']} cases")
    if info["cases_complete"] < info["cases"] or not info["sobol"]:
        print(f"aevtool: {info['cases'] - info['cases_complete']} case(s) failed: no Sobol indices (see uncertainty.csv)",
              file=sys.stderr)
    print(f"outputs written to {args.out}/")
    return 0


def case_study(args) -> int:
    from aevtool.control.registry import REFERENCE
    from aevtool.studies.case_studies import preset_note
    from aevtool.studies.comparison import print_table, run_comparison
    from aevtool.studies.runner import run_one

    if args.uncertainty:
        return uncertainty(args)
    if args.workers or args.scheduler or args.resume:
        raise ValueError("--workers, --scheduler and --resume go with --uncertainty")
    st, params = study_params(args)
    scenario, headline = st.scenario, st.headline
    note = preset_note(params, scenario)
    intro = st.intro + ("\n\n" + note if note else "")
    out = out_folder(args, f"case-study-{args.number}")
    title = f"Case study {args.number}"
    if args.strategy:
        result = run_one(params, scenario, args.strategy)
        extra = headline({args.strategy: result}, params) if args.strategy == "mpc" else ""
        result.write(out, f"{title}: {args.strategy}", intro, extra)
        results = {args.strategy: result}
    else:
        # case study 3 prices time at the charger, which the full-horizon optimum does not: no optimum row there
        with_optimum = not args.no_optimal and scenario.battery_window_K is not None
        names = list(st.strategies) + ([REFERENCE] if with_optimum else [])
        results = run_comparison(params, scenario, names, out, title, intro, headline, headline_first=st.headline_first)
    print_table(results)
    if not args.strategy:
        from aevtool.studies.comparison import comparison_headline

        print("\n".join(line.replace("**", "") for line in comparison_headline(results)))
    print(f"outputs written to {out}/")
    return 0


def drive_cycle(args) -> int:
    from aevtool.control.baselines import SpeedTraceFollower
    from aevtool.params import load_preset
    from aevtool.sim.report import table
    from aevtool.studies.drive_cycle import (
        cycle_scenario,
        energy_table,
        load_cycle,
        tracking_rms_mps,
    )
    from aevtool.studies.runner import run_one
    from aevtool.units import kelvin_text

    params = with_settings(load_preset(args.preset), args)
    b = params.battery
    if not b.soc_min < args.soc <= b.soc_max:
        raise ValueError(f"--soc {args.soc:g} is outside ({b.soc_min:g}, {b.soc_max:g}]: the preset's "
                         "battery.soc_min and battery.soc_max")
    cycle = load_cycle(args.cycle)
    name = Path(args.cycle).stem.lower()
    out = out_folder(args, f"drive-cycle-{name}")
    scenario = cycle_scenario(name, cycle, args.ambient, args.soc)
    result = run_one(params, scenario, SpeedTraceFollower(), label=f"drive-cycle {name}")
    rms = tracking_rms_mps(result.timeseries, scenario)
    result.summary["tracking_rms_speed_error_mps"] = rms
    rows = energy_table(result.summary)
    text = table(["subsystem", "Wh/km", "Wh/mi", "kWh"], rows)
    intro = (f"Drive cycle `{name}` at an ambient of {kelvin_text(args.ambient)}, vehicle cold-soaked (battery and cabin "
             f"at ambient), start SoC {args.soc}. Trace followed with an RMS speed error of {rms:.3f} m/s.")
    result.write(out, f"Drive cycle {name}", intro, "## Energy per distance\n\n" + text)
    print(f"{name}: {result.summary['distance_m'] / 1e3:.3f} km in {result.summary['duration_s']:.0f} s, "
          f"RMS speed error {rms:.3f} m/s")
    print(text)
    print(f"outputs written to {out}/")
    return 0


def tune(args) -> int:
    from aevtool.control.tuning import load_spec
    from aevtool.params import load_preset
    from aevtool.studies.tuning_report import run_tune

    params = with_settings(load_preset(args.preset), args)
    spec = load_spec(args.spec)
    out = out_folder(args, "tune")
    g = run_tune(params, spec, out, Path(args.write_preset) if args.write_preset else None,
                 with_case_study=not args.no_case_study)
    t = g["tuned_gains"]
    print(f"K_b: preset {g['preset_gains']['battery_gain_ApK']:g} A/K, tuned "
          f"{t['battery_gain_ApK'] if t['battery_gain_ApK'] is not None else 'none'} ({t['battery_reason']})")
    print(f"K_h: preset {g['preset_gains']['cabin_gain_rpmpK']:g} rpm/K, tuned "
          f"{t['cabin_gain_rpmpK'] if t['cabin_gain_rpmpK'] is not None else 'none'} ({t['cabin_reason']})")
    if args.write_preset:
        print(f"tuned preset written to {args.write_preset}")
    print(f"outputs written to {out}/")
    if args.strict and not (t["battery_feasible"] and t["cabin_feasible"]):
        print("aevtool: --strict: a loop does not meet the specification", file=sys.stderr)
        return 1
    return 0


def command_line_params(params, args):
    """The preset with --charger-kW, --target-soc, --time-value and then --set applied (each validated like any
    parameter)."""
    changes = {}
    if getattr(args, "charger_kW", None) is not None:
        changes["charger_power_W"] = args.charger_kW * 1e3
    if getattr(args, "target_soc", None) is not None:
        changes["target_soc"] = args.target_soc
    if changes:
        params = params.replace(charging=changes)
    if getattr(args, "time_value", None) is not None:
        params = params.replace(mpc={"time_value_kW": args.time_value})
    return with_settings(params, args)


def charge(args) -> int:
    from aevtool.params import load_preset
    from aevtool.studies.charging import parked_charge
    from aevtool.units import kelvin_text

    params = command_line_params(load_preset(args.preset), args)
    out = out_folder(args, "charge")
    r = parked_charge(params, args.soc, args.battery_temp, args.ambient,
                      names={"soc": "--soc ", "battery_temp_K": "--battery-temp ", "ambient_K": "--ambient "})
    r.write(out)
    s = r.summary
    print(f"{s['start_soc']:.3g} -> {s['final_soc']:.3g} in {s['duration_s'] / 60:.1f} min on a "
          f"{s['charger_W'] / 1e3:.0f} kW charger: {s['grid_energy_J'] / 3.6e6:.2f} kWh from the grid, "
          f"{s['heating_J'] / 3.6e6:.3f} kWh of it for the pack heater; battery {kelvin_text(s['final_battery_temp_K'], 1)} "
          f"({s['stop_reason']})")
    print(f"outputs written to {out}/")
    return 0


def trip(args) -> int:
    from aevtool.params import load_preset
    from aevtool.progress import say
    from aevtool.studies.trip_study import trip as run_trip

    params = command_line_params(load_preset(args.preset), args)
    strategies = [s.strip() for s in args.strategies.split(",") if s.strip()]
    out = out_folder(args, f"trip-{args.route}")
    study = run_trip(params, args.route, strategies, args.ambient, args.soc, args.reserve, args.trip_time_value,
                     args.routes_dir, progress=lambda name: say(f"trip {args.route} {name} ..."))
    study.write(out)
    for line in study.summary()["headline"]:
        print(line)
    print(f"outputs written to {out}/")
    return 0


def pareto(args) -> int:
    from aevtool.studies.pareto import pareto_study

    try:
        values = [float(v) for v in args.time_values.split(",")]
    except ValueError:
        raise ValueError(f"--time-values {args.time_values!r}: give numbers separated by commas") from None
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise ValueError(f"--workers {args.workers}: give 1 to {MAX_WORKERS}")
    st, params = study_params(args)
    out = out_folder(args, f"pareto-{args.number}")
    df = pareto_study(params, st.scenario, values, out, strategies=st.strategies, workers=args.workers,
                      scheduler=args.scheduler)
    for r in df.itertuples():
        flag = "" if r.meets_requirements else f"  MISSES: {r.missed}"
        leave = f"{r.leave_s / 60:6.1f} min" if r.leave_s == r.leave_s and r.leave_s else "  never"
        print(f"{r.label:28} {r.pack_energy_J / 3.6e6:7.3f} kWh  leaves after {leave}{flag}")
    print(f"outputs written to {out}/")
    return 0


def validate(args) -> int:
    from aevtool.params import load_preset
    from aevtool.studies.validate import run_validate

    from aevtool.studies.validate import KINDS, counts

    out = out_folder(args, "validate")
    checks = run_validate(with_settings(load_preset(args.preset), args), out)
    for kind in KINDS:
        print(f"{kind} checks:")
        for c in checks:
            if c.kind == kind:
                print(f"  {c.verdict:6} {c.quantity:78} {c.error_text}")
    for kind, n in counts(checks).items():
        print(f"{kind}: {n['checks']} checks, {n['pass']} pass, {n['FAIL']} fail")
    print(f"outputs written to {out}/")
    failed = [c for c in checks if c.verdict == "FAIL"]
    if args.strict and failed:
        print(f"aevtool: --strict: {len(failed)} check(s) fail", file=sys.stderr)
        return 1
    return 0


def sweep(args) -> int:
    import time

    from aevtool.fileio import check_writable
    from aevtool.progress import say
    from aevtool.studies.sweep import load_spec, run_sweep
    from aevtool.studies.sweep_report import write_report

    spec = load_spec(args.spec)
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise ValueError(f"--workers {args.workers}: give 1 to {MAX_WORKERS}")
    out = Path(args.out or f"out/sweep-{Path(args.spec).stem}")
    check_writable(out)
    n = len(spec.cases()) * len(spec.strategies)
    workers = min(args.workers or os.cpu_count() or 1, n)
    where = f"the Dask cluster at {args.scheduler}" if args.scheduler else f"{workers} local worker(s)"
    say(f"sweep {Path(args.spec).name}: {n} runs on {where}")
    t0 = time.perf_counter()
    df, ran = run_sweep(spec, out, workers, args.scheduler, args.resume, spec_name=Path(args.spec).name)
    report = write_report(df, spec, out, time.perf_counter() - t0, ran)
    failed = int((df["error"] != "").sum()) if "error" in df else 0
    print(f"{len(df)} runs ({ran} run now, {failed} failed); results in {out / 'results.parquet'}, report {report}")
    return 0


MAX_WORKERS = 256


def register(sub, quiet) -> None:
    """The study commands' parsers, on `sub` (argparse's subparsers)."""
    cs = sub.add_parser("case-study", help="run one of the paper's case studies (MPC, baselines and the optimum)")
    cs.add_argument("number", choices=["1", "2", "3"], help="which case study (3: the winter trip to a charger)")
    cs.add_argument("--strategy", choices=STRATEGY_NAMES, metavar="NAME",
                    help=f"run only this strategy ({', '.join(STRATEGY_NAMES)}); outputs go straight into --out")
    cs.add_argument("--no-optimal", action="store_true",
                    help="leave out the full-horizon optimum (the reference row and the gap column)")
    cs.add_argument("--preset", default="paper", help="parameter preset name or TOML file (default: paper)")
    cs.add_argument("--out", help="output folder (default: out/case-study-N[-PRESET][-paper-window])")
    cs.add_argument("--routes-dir", help="route cache for case study 2 (default: ./routes or the repository's)")
    cs.add_argument("--paper-window", action="store_true",
                    help="case study 2: the stretch that fits in the paper's 600 s instead of the whole road")
    cs.add_argument("--charger-kW", type=number(0, 1000, lo_open=True, unit="kW"), help="the charger's DC power in kW (default: the preset's, 150)")
    cs.add_argument("--target-soc", type=number(0, 1, lo_open=True), help="SoC the charge at the destination ends at (default 0.8)")
    cs.add_argument("--time-value", type=number(0, 1e4, unit="kWh/h"), help="the MPC prices an hour at the charger at this many kWh of pack "
                    "energy (kWh/h) instead of holding the battery window")
    cs.add_argument("--uncertainty", type=number(1, 4096, whole=True), metavar="N",
                    help="case study 3: sample the parameters no source pins down (N base samples of Saltelli's design, "
                         "N x 8 cases of three strategies) and report the answer's band and Sobol indices")
    on = cs.add_mutually_exclusive_group()
    on.add_argument("--workers", type=number(1, 1024, whole=True), help="with --uncertainty: local worker processes "
                    "(default: the number of cores)")
    on.add_argument("--scheduler", help="with --uncertainty: a Dask scheduler address (needs aevtool[dask])")
    cs.add_argument("--resume", action="store_true", help="with --uncertainty: keep the runs already in --out (an "
                    "interrupted study, or the same one reported again) and run only the rest")
    cs.add_argument("--set", action="append", type=parameter_setting, metavar="SECTION.KEY=VALUE",
                    help="change one parameter of the preset (repeatable), e.g. charging.plating_margin_V=0.03")
    cs.set_defaults(func=case_study)

    pa = sub.add_parser("pareto", help="sweep the MPC's value of time: pack energy against time at the charger")
    pa.add_argument("number", choices=["1", "2", "3"], help="which case study")
    pa.add_argument("--time-values", default="1,10,100,1000", help="kWh per hour, comma-separated (default 1,10,100,1000)")
    pa.add_argument("--preset", default="paper", help="parameter preset name or TOML file (default: paper)")
    pa.add_argument("--out", help="output folder (default: out/pareto-N[-PRESET][-paper-window])")
    pa.add_argument("--routes-dir", help="route cache for case study 2")
    pa.add_argument("--paper-window", action="store_true", help="case study 2: the paper's 600 s stretch")
    pa.add_argument("--charger-kW", type=number(0, 1000, lo_open=True, unit="kW"), help="the charger's DC power in kW")
    pa.add_argument("--target-soc", type=number(0, 1, lo_open=True), help="SoC the charge ends at")
    pa.add_argument("--set", action="append", type=parameter_setting, metavar="SECTION.KEY=VALUE",
                    help="change one parameter of the preset (repeatable), e.g. charging.plating_margin_V=0.03")
    pa.add_argument("--workers", type=number(1, 1024, whole=True),
                    help="local worker processes for the runs (default: the number of cores; 1 runs them here)")
    pa.add_argument("--scheduler", help="a Dask scheduler address to run on instead (needs aevtool[dask])")
    pa.set_defaults(func=pareto)

    ch = sub.add_parser("charge", help="DC fast charge of a parked pack: time, energy from the grid, heating")
    ch.add_argument("--soc", type=number(0, 1), required=True, help="state of charge at the start")
    ch.add_argument("--battery-temp", type=temperature(), required=True, help="battery temperature at the start: K (263.15) or C (-10C)")
    ch.add_argument("--ambient", type=temperature(*AMBIENT_RANGE_K), help="ambient temperature: K or C (default: the battery's)")
    ch.add_argument("--target-soc", type=number(0, 1, lo_open=True), help="SoC to charge to (default 0.8)")
    ch.add_argument("--charger-kW", type=number(0, 1000, lo_open=True, unit="kW"), help="the charger's DC power in kW (default 150)")
    ch.add_argument("--preset", default="paper", help="parameter preset name or TOML file (default: paper)")
    ch.add_argument("--out", help="output folder (default: out/charge)")
    ch.add_argument("--set", action="append", type=parameter_setting, metavar="SECTION.KEY=VALUE",
                    help="change one parameter of the preset (repeatable), e.g. charging.plating_margin_V=0.03")
    ch.set_defaults(func=charge)

    tr = sub.add_parser("trip", help="a trip of several charging stops: the stops planned, each leg driven by each strategy")
    tr.add_argument("--route", default="i91-winter", help="a route with its chargers recorded (default: the shipped "
                    "i91-winter; see `aevtool route chargers`)")
    tr.add_argument("--routes-dir", help="the route cache (default: ./routes, else the repository's)")
    tr.add_argument("--preset", default="paper", help="parameter preset name or TOML file (default: paper)")
    tr.add_argument("--soc", type=number(0, 1, lo_open=True), default=0.5, help="SoC at the start (default 0.5)")
    tr.add_argument("--ambient", type=temperature(*AMBIENT_RANGE_K), default=262.55,
                    help="ambient temperature: K or C (default 262.55 K = -10.6 C, Springfield VT's normal low on 5 January)")
    tr.add_argument("--reserve", type=number(0, 0.5), default=0.1, help="least SoC on arrival anywhere (default 0.1)")
    tr.add_argument("--time-value", dest="trip_time_value", metavar="KWH_PER_H", type=number(0, 1e4, lo_open=True),
                    default=1000.0, help="the MPC's value of time at a charger, kWh per hour (default 1000: door to door, "
                    "energy only where it buys time)")
    tr.add_argument("--strategies", default="mpc,nav-preheat,charger-heat,fewest-stops",
                    help="comma-separated, of mpc, nav-preheat, charger-heat, fewest-stops (default: all four)")
    tr.add_argument("--out", help="output folder (default: out/trip-ROUTE[-PRESET])")
    tr.add_argument("--set", action="append", type=parameter_setting, metavar="SECTION.KEY=VALUE",
                    help="change one parameter of the preset (repeatable), e.g. charging.plating_margin_V=0.03")
    tr.set_defaults(func=trip)

    dc = sub.add_parser("drive-cycle", help="follow a standard drive cycle and report energy per distance")
    dc.add_argument("cycle", help="udds, hwfet, us06, or a FASTSim-format CSV (cycSecs, cycMps, cycGrade)")
    dc.add_argument("--preset", default="paper", help="parameter preset name or TOML file (default: paper)")
    dc.add_argument("--ambient", type=temperature(*AMBIENT_RANGE_K), default=266.48, help="ambient temperature: K or C (default 266.48 K = -6.7 C = 20 F)")
    dc.add_argument("--soc", type=number(0, 1), default=0.8, help="initial state of charge (default 0.8)")
    dc.add_argument("--out", help="output folder (default: out/drive-cycle-NAME)")
    dc.add_argument("--set", action="append", type=parameter_setting, metavar="SECTION.KEY=VALUE",
                    help="change one parameter of the preset (repeatable), e.g. charging.plating_margin_V=0.03")
    dc.set_defaults(func=drive_cycle)

    tu = sub.add_parser("tune", help="linearise the lower-level loops, check stability, tune K_b and K_h")
    tu.add_argument("--preset", default="paper", help="parameter preset name or TOML file (default: paper)")
    tu.add_argument("--spec", help="TOML specification (sections battery, cabin, stability, vehicle); "
                    "defaults in aevtool/control/tuning.py")
    tu.add_argument("--out", help="output folder (default: out/tune)")
    tu.add_argument("--write-preset", help="write the preset with the tuned gains to this TOML file")
    tu.add_argument("--no-case-study", action="store_true", help="skip case study 1 with the tuned gains")
    tu.add_argument("--strict", action="store_true",
                    help="exit 1 when a loop cannot meet the specification (default: 0 once the report is written)")
    tu.add_argument("--set", action="append", type=parameter_setting, metavar="SECTION.KEY=VALUE",
                    help="change one parameter of the preset (repeatable), e.g. charging.plating_margin_V=0.03")
    tu.set_defaults(func=tune)

    sw = sub.add_parser("sweep", help="run a base scenario over axes (local processes or a Dask cluster)")
    sw.add_argument("spec", help="TOML sweep specification (see aevtool/studies/sweep.py or analysis/sweep_case1.toml)")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--workers", type=number(1, 1024, whole=True), help="local worker processes (default: the number of cores)")
    where.add_argument("--scheduler", help="a Dask scheduler address, e.g. tcp://10.0.0.5:8786 (needs aevtool[dask])")
    sw.add_argument("--out", help="output folder (default: out/sweep-SPEC)")
    sw.add_argument("--resume", action="store_true", help="keep the runs already in --out and run only the others")
    sw.set_defaults(func=sweep)

    va = sub.add_parser("validate", help="every model against its external reference; maps as tables")
    va.add_argument("--preset", default="paper", help="parameter preset name or TOML file (default: paper)")
    va.add_argument("--out", help="output folder (default: out/validate)")
    va.add_argument("--strict", action="store_true", help="exit 1 when a check fails (default: 0 once written)")
    va.add_argument("--set", action="append", type=parameter_setting, metavar="SECTION.KEY=VALUE",
                    help="change one parameter of the preset (repeatable), e.g. charging.plating_margin_V=0.03")
    va.set_defaults(func=validate)
