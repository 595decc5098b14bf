"""The `aevtool` command line: parse, call the library, print. No physics here; heavy imports are
made inside the commands so that `aevtool --help` answers at once."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _case_study(args) -> int:
    from aevtool.case_studies import STUDIES
    from aevtool.params import load_preset
    from aevtool.runner import STRATEGY_NAMES, print_table, run_comparison, run_one, write_result

    make, intro, headline = STUDIES[args.number]
    params = load_preset(args.preset)
    scenario = make()
    out = Path(args.out or f"out/case-study-{args.number}")
    title = f"Case study {args.number}"
    if args.strategy:
        result = run_one(params, scenario, args.strategy)
        extra = headline({args.strategy: result}) if args.strategy == "mpc" else ""
        write_result(out, result, f"{title}: {args.strategy}", intro, extra)
        results = {args.strategy: result}
    else:
        results = run_comparison(params, scenario, list(STRATEGY_NAMES), out, title, intro, headline)
    print_table(results)
    print(f"outputs written to {out}/")
    return 0


def _drive_cycle(args) -> int:
    from aevtool.baselines import SpeedTraceFollower
    from aevtool.drive_cycle import cycle_scenario, energy_table, load_cycle, tracking_rms_mps
    from aevtool.params import load_preset
    from aevtool.report import table
    from aevtool.runner import Progress, write_result
    from aevtool.simulate import simulate

    params = load_preset(args.preset)
    cycle = load_cycle(args.cycle)
    name = Path(args.cycle).stem.lower()
    scenario = cycle_scenario(name, cycle, args.ambient, args.soc)
    progress = Progress(f"drive-cycle {name}", scenario.max_time_s)
    result = simulate(params, scenario, SpeedTraceFollower(), progress=progress)
    progress.done()
    rms = tracking_rms_mps(result.timeseries, scenario)
    result.summary["tracking_rms_speed_error_mps"] = rms
    rows = energy_table(result.summary)
    text = table(["subsystem", "Wh/km", "Wh/mi", "kWh"], rows)
    intro = (f"Drive cycle `{name}` at an ambient of {args.ambient:.2f} K, vehicle cold-soaked (battery and cabin "
             f"at ambient), start SoC {args.soc}. Trace followed with an RMS speed error of {rms:.3f} m/s.")
    out = Path(args.out or f"out/drive-cycle-{name}")
    write_result(out, result, f"Drive cycle {name}", intro, "## Energy per distance\n\n" + text)
    print(f"{name}: {result.summary['distance_m'] / 1e3:.3f} km in {result.summary['duration_s']:.0f} s, "
          f"RMS speed error {rms:.3f} m/s")
    print(text)
    print(f"outputs written to {out}/")
    return 0


def _tune(args) -> int:
    from aevtool.params import load_preset
    from aevtool.tuning import load_spec
    from aevtool.tuning_report import run_tune

    params = load_preset(args.preset)
    spec = load_spec(args.spec)
    out = Path(args.out or "out/tune")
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
    return 0 if t["battery_feasible"] and t["cabin_feasible"] else 1


def _presets(args) -> int:
    from aevtool.params import available_presets, load_preset

    if args.name:
        import json

        print(json.dumps(load_preset(args.name).as_dict(), indent=2))
    else:
        print("\n".join(available_presets()))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aevtool", description="Optimal energy management of autonomous "
                                     "electric vehicles in cold weather: plant, MPC, baselines, case studies.")
    parser.add_argument("--version", action="version", version="aevtool 0.1.0")
    sub = parser.add_subparsers(dest="command", required=True)

    cs = sub.add_parser("case-study", help="run one of the paper's case studies (MPC and baselines)")
    cs.add_argument("number", choices=["1"], help="which case study")
    cs.add_argument("--strategy", help="run only this strategy (mpc, propulsion-priority, heat-from-start, "
                    "distance-preheat); outputs go straight into --out")
    cs.add_argument("--preset", default="paper", help="parameter preset name or TOML file (default: paper)")
    cs.add_argument("--out", help="output folder (default: out/case-study-N)")
    cs.set_defaults(func=_case_study)

    dc = sub.add_parser("drive-cycle", help="follow a standard drive cycle and report energy per distance")
    dc.add_argument("cycle", help="udds, hwfet, us06, or a FASTSim-format CSV (cycSecs, cycMps, cycGrade)")
    dc.add_argument("--preset", default="paper")
    dc.add_argument("--ambient", type=float, default=266.48, help="ambient temperature in K (default 266.48 = 20 F)")
    dc.add_argument("--soc", type=float, default=0.8, help="initial state of charge (default 0.8)")
    dc.add_argument("--out", help="output folder (default: out/drive-cycle-NAME)")
    dc.set_defaults(func=_drive_cycle)

    tu = sub.add_parser("tune", help="linearise the lower-level loops, check stability, tune K_b and K_h")
    tu.add_argument("--preset", default="paper")
    tu.add_argument("--spec", help="TOML specification (sections battery, cabin, stability, vehicle); "
                    "defaults in aevtool/tuning.py")
    tu.add_argument("--out", help="output folder (default: out/tune)")
    tu.add_argument("--write-preset", help="write the preset with the tuned gains to this TOML file")
    tu.add_argument("--no-case-study", action="store_true", help="skip case study 1 with the tuned gains")
    tu.set_defaults(func=_tune)

    pr = sub.add_parser("presets", help="list the parameter presets, or print one")
    pr.add_argument("name", nargs="?")
    pr.set_defaults(func=_presets)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "strategy", None):
        from aevtool.runner import STRATEGY_NAMES

        if args.strategy not in STRATEGY_NAMES:
            print(f"aevtool: error: --strategy {args.strategy!r} is unknown; choose one of "
                  f"{', '.join(STRATEGY_NAMES)}", file=sys.stderr)
            return 2
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"aevtool: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
