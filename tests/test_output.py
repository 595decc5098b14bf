import json
import re
from pathlib import Path

import pandas as pd
import pytest

from aevtool.control.baselines import DistancePreheat
from aevtool.fileio import atomic_write
from aevtool.sim.output import CONTRACT_COLUMNS, write_run
from aevtool.sim.simulate import simulate
from aevtool.studies.case_studies import case_study_1

CONTRACT = Path(__file__).resolve().parents[1] / "docs" / "output-contract.md"
SUMMARY_KEYS = ["schema", "command", "strategy", "preset", "dt_s", "duration_s", "distance_m", "destination_m",
                "reached", "arrival_time_s", "deadline_s", "final_soc", "final_battery_temp_K", "battery_window_K",
                "battery_ready", "cabin_comfort_K", "cabin_comfort_violation_Ks", "energy_J", "energy_Wh_per_km",
                "solver", "wall_time_s", "parameters", "notes"]


@pytest.fixture(scope="module")
def run(params):
    return simulate(params, case_study_1(), DistancePreheat())


def test_contract_columns_are_the_documented_ones():
    documented = re.findall(r"^\| (\w+) \|", CONTRACT.read_text(), flags=re.M)
    assert [c for c in documented if c != "column"] == CONTRACT_COLUMNS


def test_written_outputs_follow_the_contract(run, params, tmp_path):
    run.write(tmp_path, "test")
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert list(df.columns[: len(CONTRACT_COLUMNS)]) == CONTRACT_COLUMNS
    assert df.time_s.iloc[0] == 0.0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["schema"] == 1 and summary["command"] == "case-study 1"
    assert set(summary["energy_J"]) == {"propulsion", "hvac", "heater", "auxiliary", "ptc", "cooler", "total", "chemical", "joule"}
    # the cells give the terminal energy plus their Joule heat and what the RC branch stores
    e = summary["energy_J"]
    assert e["chemical"] > e["total"] > 0
    b = params.battery
    ts = pd.read_csv(tmp_path / "timeseries.csv")
    stored = b.n_cells * 0.5 * b.c1_F * (ts["vc_V"].iloc[-1] ** 2 - ts["vc_V"].iloc[0] ** 2)
    assert ts["rc_power_W"].sum() == pytest.approx(stored, rel=1e-8)
    assert e["chemical"] - e["total"] == pytest.approx(e["joule"] + stored, rel=1e-8)
    assert summary["parameters"]["vehicle"]["mass_kg"] == 1800.0
    assert (tmp_path / "report.md").read_text().startswith("# test")
    for fig in ("run",):
        assert (tmp_path / "figures" / f"{fig}.png").stat().st_size > 1000
    assert not list(tmp_path.rglob("*.tmp"))


def test_summary_energy_is_the_integral_of_the_time_series(run):
    df = run.timeseries.iloc[:-1]
    assert run.summary["energy_J"]["total"] == pytest.approx(df.battery_power_W.sum() * 1.0)
    assert run.summary["reached"] and run.summary["battery_ready"]


def test_a_failed_write_leaves_no_file(tmp_path):
    target = tmp_path / "x.csv"

    def broken(path):
        path.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(target, broken)
    assert list(tmp_path.iterdir()) == []


def test_missing_contract_column_is_refused(run, tmp_path):
    with pytest.raises(ValueError, match="lacks contract column"):
        write_run(tmp_path, run.timeseries.drop(columns=["soc"]), run.summary)
    assert not (tmp_path / "timeseries.csv").exists()


def test_figures_drawn_in_the_background_are_the_figures_drawn_here(tmp_path):
    """A figure drawn in a forked process is byte for byte the one drawn in the caller; one whose drawing fails
    there is drawn again in the caller, which raises its error; nothing is left running or on disk."""
    import multiprocessing

    from aevtool.fileio import atomic_write
    from aevtool.plotting import BackgroundFigures, figure_saver

    def line(slope):
        def draw(figs):
            fig, ax = figs.subplots(figsize=(3, 2))
            ax.plot([0, 1, 2], [0, slope, 2 * slope], label=f"slope {slope}")
            ax.legend()
            return fig
        return figure_saver(draw)

    def broken(figs):
        raise ValueError("no such column: speed_mps")

    savers = {f"{k}.png": line(k) for k in range(4)}
    for name, save in savers.items():
        save(tmp_path / f"here-{name}")
    with BackgroundFigures() as drawing:
        drawing.start("runs", savers)
        drawing.start("bad", {"bad.png": figure_saver(broken)})
        scratch = drawing._dir
        for name, write in drawing.writers("runs").items():
            atomic_write(tmp_path / name, write)
        with pytest.raises(ValueError, match="speed_mps"):
            drawing.writers("bad")["bad.png"](tmp_path / "bad.png")
    for name in savers:
        assert (tmp_path / name).read_bytes() == (tmp_path / f"here-{name}").read_bytes()
    assert not multiprocessing.active_children()
    assert scratch is None or not scratch.exists()


def _square_or_fail(x):
    import os

    if x < 0:
        raise ValueError(f"x = {x} must be >= 0 (pid {os.getpid()})")
    return x * x, os.getpid()


def test_forked_work_gives_the_callers_value_and_raises_the_callers_error(monkeypatch):
    """A forked call's value is the call's (computed in another process where a core is spare); a call that
    fails there is made again in the caller, which raises it; with no spare core the caller makes it."""
    import multiprocessing
    import os
    import time

    from aevtool import forked
    from aevtool.forked import Forked

    job = Forked(_square_or_fail, 7)
    ran_beside = job.start()
    value, pid = job.result()
    assert value == 49 and (pid != os.getpid()) == ran_beside == (forked.spare_cores() > 0)
    bad = Forked(_square_or_fail, -1)
    bad.start()
    with pytest.raises(ValueError, match=f"pid {os.getpid()}"):
        bad.result()
    monkeypatch.setattr(forked, "spare_cores", lambda: 0)
    alone = Forked(_square_or_fail, 3)
    assert not alone.start() and alone.result() == (9, os.getpid())
    monkeypatch.undo()
    slow = Forked(time.sleep, 60)
    if slow.start():
        slow.stop()
    assert not multiprocessing.active_children()


def test_out_deletes_only_what_aevtool_wrote_as_it_wrote_it(params, tmp_path, capsys):
    """A manifest that lists files aevtool never wrote (a thesis, a data file), or files changed since it wrote them,
    makes no run delete or replace them: they are left alone and named; the files still as aevtool wrote them are
    replaced."""
    import json

    import aevtool as aev

    sc = aev.Scenario(grade=0.0, ambient_K=268.0, destination_m=600.0, deadline_s=40.0, warmup_s=20.0,
                      battery_window_K=None, charge_on_arrival=False, command="test")
    run = aev.simulate(params, sc, aev.make_strategy("propulsion-priority"))
    run.write(tmp_path)
    (tmp_path / "thesis.docx").write_text("years of work")
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "keep.csv").write_text("a,b\n1,2\n")
    manifest = tmp_path / ".aevtool-outputs.json"
    data = json.loads(manifest.read_text())
    data["files"] += ["thesis.docx", "data/keep.csv"]
    manifest.write_text(json.dumps(data))
    (tmp_path / "report.md").write_text("my notes\n")   # changed since aevtool wrote it
    with pytest.raises(ValueError, match="report.md is not an aevtool output as aevtool wrote it"):
        run.write(tmp_path)
    (tmp_path / "report.md").unlink()
    capsys.readouterr()
    run.write(tmp_path, figures={})   # writes no figure: the earlier run.png is its to remove
    err = capsys.readouterr().err
    assert (tmp_path / "thesis.docx").read_text() == "years of work" and (tmp_path / "data" / "keep.csv").is_file()
    assert "left alone" in err and "thesis.docx" in err and "data/keep.csv" in err
    assert not (tmp_path / "figures" / "run.png").exists() and (tmp_path / "report.md").is_file()


def _read_only_out(tmp_path, where):
    """A folder no file can be made in: a chmod 500 folder (not for root), or /proc (Linux, even for root)."""
    import os
    import sys

    if where == "proc":
        if not sys.platform.startswith("linux"):
            pytest.skip("/proc is Linux's")
        return Path("/proc") / "aevtool-out"
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    if os.access(ro, os.W_OK):
        os.chmod(ro, 0o700)
        pytest.skip("this user writes into read-only folders (root)")
    return ro / "x"


@pytest.mark.parametrize("where", ["chmod", "proc"])
def test_an_out_that_cannot_be_written_is_refused_before_any_work(tmp_path, capsys, monkeypatch, where):
    import os

    from aevtool import cli
    from aevtool.studies import comparison

    def no_work(*a, **k):
        raise AssertionError("the study ran before --out was checked")

    monkeypatch.setattr(comparison, "run_comparison", no_work)
    out = _read_only_out(tmp_path, where)
    try:
        assert cli.main(["case-study", "1", "--no-optimal", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"--out {out}: cannot write there" in err and ".aevtool-new" not in err
    finally:
        if where == "chmod":
            os.chmod(out.parent, 0o700)


@pytest.mark.slow
def test_a_full_disk_while_drawing_names_out_and_leaves_it_as_it_was(tmp_path, capsys, monkeypatch):
    import errno

    import matplotlib.figure

    from aevtool import cli

    def full(self, path, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    out = tmp_path / "o"
    assert cli.main(["case-study", "1", "--no-optimal", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"cannot use --out {out}: No space left on device" in err, err
    assert not out.exists() or not any(out.iterdir())


def _documented_keys(section: str) -> list[str]:
    """The back-quoted names in the bullet list of a section of docs/output-contract.md."""
    text = CONTRACT.read_text().split(f"## {section}", 1)[1].split("\n## ", 1)[0]
    bullets = "\n".join(ln for ln in text.splitlines() if ln.startswith(("- ", "  ")))
    return re.findall(r"`(\w+)`", bullets)


def test_the_charge_command_writes_its_documented_contract(tmp_path):
    from aevtool import cli
    from aevtool.sim.charge import CHARGE_COLUMNS

    assert cli.main(["-q", "charge", "--soc", "0.3", "--battery-temp", "-5C", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["schema"] == 1 and s["command"] == "charge"
    assert set(s) == set(_documented_keys("charge:"))
    assert list(pd.read_csv(tmp_path / "timeseries.csv").columns) == CHARGE_COLUMNS
    assert sum(s["time_by_limit_s"].values()) == pytest.approx(s["duration_s"])


@pytest.mark.slow
def test_the_pareto_study_writes_its_documented_contract_and_reads_back(params, tmp_path):
    """``aev.pareto`` writes what ``aevtool pareto`` writes (the documented keys and columns), and
    ``aev.ParetoResult.read`` loads it back."""
    import aevtool as aev

    sc = aev.Scenario(grade=0.0, ambient_K=263.0, destination_m=600.0, deadline_s=30.0, battery_window_K=None,
                      command="case-study 9")
    res = aev.pareto(params, sc, [10.0], strategies=("mpc", "charger-heat"), workers=1)
    assert list(res.runs.label) == ["mpc (no value of time)", "mpc, 10 kWh/h", "charger-heat"]
    res.write(tmp_path)
    df = res.runs
    s = json.loads((tmp_path / "summary.json").read_text())
    documented = _documented_keys("pareto:")
    assert s["schema"] == 1 and s["command"] == "pareto 9" and s["time_values_kW"] == [10.0]
    assert list(s) == documented[:len(s)]
    columns = documented[len(s):]
    assert list(pd.read_csv(tmp_path / "pareto.csv").columns) == columns == list(df.columns)
    assert [r["label"] for r in s["runs"]] == list(df.label)
    back = aev.ParetoResult.read(tmp_path)
    assert back.summary == s
    pd.testing.assert_frame_equal(back.runs[["label", "strategy"]], df[["label", "strategy"]])
    assert back.runs.pack_energy_J.to_numpy() == pytest.approx(df.pack_energy_J.to_numpy(), rel=1e-7)
    with pytest.raises(ValueError, match="not a value of time > 0"):
        aev.pareto(params, sc, [0.0])


@pytest.mark.slow
def test_pareto_on_two_worker_processes_writes_the_same_bytes_as_in_one(params, tmp_path):
    """The runs of a pareto study spread over local worker processes give the very files a run in this process
    writes: pareto.csv and summary.json byte for byte."""
    import aevtool as aev

    sc = aev.Scenario(grade=0.0, ambient_K=263.0, destination_m=600.0, deadline_s=30.0, battery_window_K=None,
                      command="case-study 9")
    for workers in (1, 2):
        aev.pareto(params, sc, [10.0, 100.0], strategies=("mpc", "charger-heat"), workers=workers).write(
            tmp_path / str(workers))
    for name in ("pareto.csv", "summary.json"):
        assert (tmp_path / "1" / name).read_bytes() == (tmp_path / "2" / name).read_bytes(), name
