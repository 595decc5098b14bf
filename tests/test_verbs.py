"""The command line's verbs in the API: ``aev.charge``, ``aev.pareto``, ``aev.validate`` return results that write
what the command writes and read it back; ``SimResult.predictions`` and ``plot(variables=...)``; ``--set``."""
from __future__ import annotations

import json

import pandas as pd
import pytest

import aevtool as aev
from aevtool import cli
from aevtool.sim.report import arrival_predictions


def test_a_charge_from_the_api_is_the_commands_and_reads_back(realistic, tmp_path):
    r = aev.charge(realistic, 0.2, 268.15, 268.15, target_soc=0.6, charger_kW=100.0)
    assert r.summary["charger_W"] == 100e3 and r.summary["final_soc"] >= 0.6 and r.summary["schema"] == 1
    r.write(tmp_path / "api")
    assert cli.main(["-q", "charge", "--preset", "realistic", "--soc", "0.2", "--battery-temp", "-5C", "--target-soc",
                     "0.6", "--charger-kW", "100", "--out", str(tmp_path / "cli")]) == 0
    api, cmd = aev.ChargeResult.read(tmp_path / "api"), aev.ChargeResult.read(tmp_path / "cli")
    assert api.summary == cmd.summary
    pd.testing.assert_frame_equal(api.timeseries, cmd.timeseries)
    assert len(r.plot().axes) == 3
    with pytest.raises(ValueError, match=r"battery_temp_K = 100 K is outside the pack's range"):
        aev.charge(realistic, 0.2, 100.0)
    with pytest.raises(ValueError, match="not a charge's"):
        (tmp_path / "x").mkdir()
        (tmp_path / "x" / "timeseries.csv").write_text("a\n1\n")
        (tmp_path / "x" / "summary.json").write_text(json.dumps({"command": "case-study 1"}))
        aev.ChargeResult.read(tmp_path / "x")


@pytest.mark.slow
def test_the_mpc_records_what_it_expected_and_the_run_keeps_it(params, tmp_path):
    """One row per step and node; the first node of each step's plan is the state it started from, and the last
    step's predicted arrival is within a tenth of a kelvin and 0.001 SoC of the arrival itself."""
    sc = aev.case_study_1().replace(destination_m=3000.0, deadline_s=110.0, warmup_s=60.0, battery_window_K=None)
    r = aev.simulate(params, sc, aev.MPCStrategy())
    pred, ts = r.predictions, r.timeseries
    steps = ts.time_s.iloc[:-1].to_numpy()
    assert sorted(pred.step_time_s.unique()) == pytest.approx(steps, abs=1e-3)
    first = pred[pred.node == 0].set_index("step_time_s")
    assert first.soc.to_numpy() == pytest.approx(ts.soc.iloc[:-1].to_numpy(), abs=1e-6)
    assert first.cell_near_temp_K.to_numpy() == pytest.approx(ts.cell_near_temp_K.iloc[:-1].to_numpy(), abs=1e-3)
    last = arrival_predictions(pred).iloc[-1]
    assert last.coldest_cell_temp_K == pytest.approx(ts.battery_coldest_temp_K.iloc[-1], abs=0.1)
    assert last.soc == pytest.approx(ts.soc.iloc[-1], abs=1e-3)
    written = r.write(tmp_path)
    assert {p.name for p in written} >= {"predictions.parquet", "predictions.png"}
    back = aev.SimResult.read(tmp_path)
    pd.testing.assert_frame_equal(back.predictions, pred)
    assert aev.simulate(params, sc, aev.make_strategy("charger-heat")).predictions is None


def test_plot_takes_a_list_of_variables(params):
    r = aev.simulate(params, aev.case_study_1().replace(max_time_s=30.0), aev.make_strategy("heat-from-start"))
    fig = r.plot(variables=["soc", "battery_coldest_temp_K"])
    assert [a.get_ylabel() for a in fig.axes] == ["soc", "battery_coldest_temp_K"]
    assert fig.axes[-1].get_xlabel() == "time [min]"
    with pytest.raises(ValueError, match=r"plot\(variables=\['nope'\]\): give columns of the time series"):
        r.plot(variables=["nope"])


def test_set_changes_one_parameter_on_every_simulating_command(tmp_path, capsys):
    out = tmp_path / "c"
    assert cli.main(["-q", "charge", "--soc", "0.2", "--battery-temp", "-5C", "--preset", "realistic", "--set",
                     "charging.plating_margin_V=0.02", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["parameters"]["charging"]["plating_margin_V"] == 0.02
    for argv, msg in ((["charge", "--soc", "0.2", "--battery-temp", "270", "--set", "charging.plating_margin_V=9"],
                       "charging.plating_margin_V = 9.0 is outside the allowed range [0, 0.1]"),
                      (["case-study", "1", "--set", "battery.nope=1"], "--set battery.nope: no such parameter"),
                      (["drive-cycle", "udds", "--set", "battery"], "give SECTION.KEY=VALUE"),
                      (["case-study", "3", "--uncertainty", "2", "--set", "mpc.time_value_kW=5"],
                       "--set cannot go with it")):
        assert cli.main([*argv, "--out", str(tmp_path / "x")]) == 2, argv
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") == 1, err
    args = cli.build_parser().parse_args(["case-study", "1", "--set", "mpc.time_value_kW=5"])
    from aevtool.cli.args import out_folder

    assert out_folder(args, "case-study-1").name.startswith("case-study-1-set-")


def test_a_run_shows_its_summary_as_a_table_in_a_notebook(params):
    r = aev.simulate(params, aev.case_study_1().replace(max_time_s=20.0), aev.make_strategy("propulsion-priority"))
    text = r._repr_html_()
    assert text.startswith("<table><caption>SimResult(&#x27;propulsion-priority&#x27;")
    assert "<th style='text-align:left'>energy: total</th>" in text and text.count("<tr>") > 10
