"""The paper reproduction (``ghc-gym reproduce --quick``): its claims checked on the computed data.

One quick run of every experiment (250 Hz control, 7 s phases; the force experiment at 1 kHz) is
shared by the tests. The tolerances are those the issue of each figure states (1e-4 for top tasks,
5 % of the desired force, limits never exceeded) and are justified in the experiment modules.
"""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ghc_gym.experiments import EXPERIMENTS, Settings, jerk_integral, reproduce
from ghc_gym.experiments.force import FORCE_TOLERANCE, SETTLE_AFTER
from ghc_gym.experiments.progress import ProgressBar
from ghc_gym.experiments.switching import GAP_THRESHOLD, top_tasks
from ghc_gym.plotting import PRESET_LABEL
from ghc_gym.robots import get_robot

PRESETS = ("paper", "real")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    summary = reproduce(None, out, Settings.make(quick=True), workers=2, show_progress=False)
    return out, summary


def load_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    return {name: values[:, k] for k, name in enumerate(header)}


def experiment(summary, name, preset):
    return summary["experiments"][name]["presets"][preset]


# ---------------------------------------------------------------------------------------- 6.1 static
@pytest.mark.parametrize("preset", PRESETS)
def test_table1_top_task_errors_below_1e4_for_ghc_and_hqp(quick, preset):
    _, summary = quick
    s = experiment(summary, "switching", preset)
    assert [p["hierarchy"] for p in s["phases"]] == ["3>2>1", "1>2>3", "2>1>3", "1>3", "1>2>3"]
    for p in s["phases"]:
        (top,) = top_tasks(p["hierarchy"])
        t = p["tasks"][top]
        assert t["role"] == "top"
        assert t["ghc"] < 1e-4 and t["hqp"] < 1e-4, (preset, p["hierarchy"], t)
        # The other tasks are not satisfied: the targets conflict (a non-trivial experiment).
        others = [x["ghc"] for i, x in enumerate(p["tasks"]) if i != top]
        assert max(others) > 1e-2


@pytest.mark.parametrize("preset", PRESETS)
def test_table1_steady_state_matches_the_recorded_series(quick, preset):
    out, summary = quick
    s = experiment(summary, "switching", preset)
    data = load_csv(out / "data" / f"switching_{preset}_hqp.csv")
    phase = summary["settings"]["phase_duration"]
    window = summary["settings"]["steady_window"]
    for p in s["phases"]:
        mask = (data["t"] >= p["end_s"] - window) & (data["t"] < p["end_s"] - 1e-9)
        for task in p["tasks"]:
            from_csv = data[f"error[{task['task']}]"][mask].mean()
            # The CSV keeps every other or third tick: the means agree to a few per cent.
            assert from_csv == pytest.approx(task["hqp"], rel=0.05, abs=1e-7)
    assert s["phases"][-1]["end_s"] == pytest.approx(5 * phase)


@pytest.mark.parametrize("preset", PRESETS)
def test_table1_gaps_above_5_percent_are_listed_and_explained(quick, preset):
    out, summary = quick
    s = experiment(summary, "switching", preset)
    expected = [
        (p["phase"], t["task"])
        for p in s["phases"]
        for t in p["tasks"]
        if t["role"] != "top" and abs(t["relative_gap"]) > GAP_THRESHOLD
    ]
    assert [(g["phase"], g["task"]) for g in s["gaps_above_threshold"]] == expected
    report = (out / "report.md").read_text()
    (section,) = [x for x in report.split("#### Table 1 analogue, ") if x.startswith(PRESET_LABEL[preset])]
    for g in s["gaps_above_threshold"]:
        (row,) = [
            ln
            for ln in section.splitlines()
            if ln.startswith(f"| {g['phase']} | `{g['hierarchy']}` | {g['task']} |")
        ]
        assert f"{g['relative_gap']:+.1%}" in row
        why = row.rstrip(" |").rsplit("|", 1)[1].strip()
        assert why.split(":")[0] in {
            "deleted",
            "lowest task",
            "GHC stops short of the minimum under the higher tasks (eq. 13)",
            "another local minimum (path-dependent)",
        }, row
        if g["role"] != "lower":
            continue
        # The explanation is measured: HQP's lower task rests at a minimum of its error under the
        # higher tasks (free gradient ~0); where GHC's is worse, GHC's end state has gradient left.
        assert g["free_gradient_hqp"] < 0.05, g
        if not g["below"]:  # the lowest task (posture, J = I) is at its minimum under both
            assert g["free_gradient_ghc_0.005s"] < 0.05, g
        elif g["relative_gap"] > 0:
            assert g["free_gradient_ghc_0.005s"] > 2 * g["free_gradient_hqp"], g
            assert "eq. 13" in why


@pytest.mark.parametrize("preset", PRESETS)
def test_fig5_jerk_of_slow_ghc_below_fast_ghc_and_hqp(quick, preset):
    _, summary = quick
    jerk = experiment(summary, "switching", preset)["jerk_integral"]
    assert jerk["ghc_2s"] < jerk["ghc_0.005s"]
    assert jerk["ghc_2s"] < jerk["hqp"]
    # Around the changes even the 5 ms GHC transition is smoother than HQP's instant switch.
    near = experiment(summary, "switching", preset)["jerk_near_switches"]
    assert near["ghc_2s"] < near["ghc_0.005s"] < near["hqp"]
    assert all(0 < near[v] <= jerk[v] for v in near)


@pytest.mark.parametrize("preset", PRESETS)
def test_jerk_spikes_away_from_the_changes_are_rank_flips_of_the_projectors(quick, preset):
    _, summary = quick
    s = experiment(summary, "switching", preset)
    for variant, spikes in s["jerk_spikes_away_from_switches"].items():
        # What the report says of them: each coincides with a jump of the projectors recomputed
        # from the recorded states, and together they are a small part of the run's jerk.
        assert spikes["rank_flips"] == min(spikes["ticks"], 20), variant
        assert spikes["jerk"] < 0.5 * s["jerk_integral"][variant], variant


@pytest.mark.parametrize("preset", PRESETS)
def test_switching_runs_respect_limits_without_fallback(quick, preset):
    _, summary = quick
    for variant, lim in experiment(summary, "switching", preset)["limits"].items():
        # GHC: one QP, bounds met to the solver's accuracy. HQP: each lower level of the cascade
        # widens the inequality rows by 5e-5 (rad/s^2, N m) so that piqp finds them feasible, which
        # lets the next velocity exceed its bound by a few 1e-6 relative.
        tol = 1e-5 if variant == "hqp" else 1e-6
        assert lim["max_velocity_ratio"] <= 1 + tol, variant
        assert lim["max_torque_ratio"] <= 1 + tol, variant
        assert lim["fallback_ticks"] == 0, variant


@pytest.mark.parametrize("preset", PRESETS)
def test_top_task_kept_on_top_is_disturbed_only_where_a_bound_binds(quick, preset):
    _, summary = quick
    (kept,) = experiment(summary, "switching", preset)["top_task_kept"]
    assert (kept["phase"], kept["task"]) == (5, "ee")  # 1>3 => 1>2>3: the elbow re-inserted below
    for variant in ("ghc_0.005s", "ghc_2s", "hqp"):
        x = kept[variant]
        if x["peak_error"] > 1e-3:  # a disturbance of the top task above a millimetre ...
            assert max(x["max_velocity_ratio"], x["max_torque_ratio"]) > 0.999, (variant, x)  # ... is a bound
    # GHC's top task stays within 0.1 mm through the insertion here.
    assert kept["ghc_0.005s"]["peak_error"] < 1e-4 and kept["ghc_2s"]["peak_error"] < 1e-4


@given(arrays(np.float64, (20, 3), elements=st.floats(-1e3, 1e3)), st.floats(-1e3, 1e3))
def test_jerk_integral_is_the_total_variation_of_the_accelerations(qacc, offset):
    cum = jerk_integral(qacc)
    assert cum.shape == (20,) and cum[0] == 0.0
    assert np.all(np.diff(cum) >= 0)
    assert cum[-1] == pytest.approx(
        sum(np.abs(qacc[k] - qacc[k - 1]).sum() for k in range(1, 20)), rel=1e-9, abs=1e-9
    )
    np.testing.assert_allclose(jerk_integral(qacc + offset), cum, rtol=1e-9, atol=1e-6)


def test_jerk_integral_of_a_sampled_sine():
    # qdd = A sin(w t): integral of |dqdd/dt| over one period is 4 A whatever the sampling.
    t = np.linspace(0.0, 2 * np.pi, 2001)
    qacc = np.column_stack([3.0 * np.sin(t), np.zeros_like(t)])
    assert jerk_integral(qacc)[-1] == pytest.approx(12.0, rel=1e-5)
    with pytest.raises(ValueError, match="qacc must be"):
        jerk_integral(np.zeros(5))


# ---------------------------------------------------------------------------------------- 6.1 lemniscate
@pytest.mark.parametrize("preset", PRESETS)
def test_fig8_velocities_and_torques_within_limits(quick, preset):
    out, summary = quick
    s = experiment(summary, "lemniscate", preset)
    assert s["max_velocity_ratio"] <= 1 + 1e-6 and s["max_torque_ratio"] <= 1 + 1e-6
    limits = get_robot("kuka_lwr4").limits(preset)
    data = load_csv(out / "data" / f"lemniscate_{preset}_ghc.csv")
    v = np.column_stack([data[f"v[j{j + 1}]"] for j in range(7)])
    tau = np.column_stack([data[f"tau[j{j + 1}]"] for j in range(7)])
    # Independently of the summary: the saved series against the preset's own limits.
    assert np.max(np.abs(v) / limits.v_max) <= 1 + 1e-6
    assert np.max(np.abs(tau) / limits.tau_max) <= 1 + 1e-6
    if preset == "paper":  # the low paper limits do bind: the check is not vacuous
        assert s["max_velocity_ratio"] > 0.99 or s["max_torque_ratio"] > 0.99


@pytest.mark.parametrize("preset", PRESETS)
def test_lemniscate_is_tracked_when_the_end_effector_is_on_top(quick, preset):
    _, summary = quick
    s = experiment(summary, "lemniscate", preset)
    on_top = [p for p in s["phases"] if p["ee_on_top"]]
    assert [p["hierarchy"] for p in on_top] == ["1>2>3", "1>3", "1>2>3"]
    # 0.2 m lemniscate: the error with the end effector on top is a small fraction of it.
    assert max(p["ee_rms_m"] for p in on_top) < 0.01
    below = next(p for p in s["phases"] if p["hierarchy"] == "3>2>1")
    assert below["ee_rms_m"] > 10 * max(p["ee_rms_m"] for p in on_top)


# ---------------------------------------------------------------------------------------- 6.2 force
@pytest.mark.parametrize("preset", PRESETS)
def test_fig10_force_error_below_5_percent_from_1_s_after_impact(quick, preset):
    out, summary = quick
    s = experiment(summary, "force", preset)
    assert s["impact_time_s"] is not None
    assert s["observed_after_settle_s"] >= 1.0
    assert s["max_error_after_settle"] < FORCE_TOLERANCE
    assert s["impact_peak_n"] >= s["desired_force_n"]
    data = load_csv(out / "data" / f"force_{preset}_ghc.csv")
    after = data["t"] >= s["impact_time_s"] + SETTLE_AFTER
    f_star = s["desired_force_n"]
    assert np.max(np.abs(data["force"][after] - f_star)) / f_star < FORCE_TOLERANCE
    assert s["max_torque_ratio"] <= 1 + 1e-6


# ---------------------------------------------------------------------------------------- 6.3 non-strict
@pytest.mark.parametrize("preset", PRESETS)
def test_fig11_trade_off_is_monotone_in_alpha12(quick, preset):
    _, summary = quick
    rows = experiment(summary, "nonstrict", preset)["rows"]
    assert [r["alpha12"] for r in rows] == [0.2, 0.5, 0.8]
    elbow = [r["elbow_m"] for r in rows]
    ee = [r["ee_m"] for r in rows]
    assert elbow[0] > elbow[1] > elbow[2]
    assert ee[0] < ee[1] < ee[2]


# ---------------------------------------------------------------------------------------- 7 timing
def test_timing_covers_fig12_and_prints_the_paper_numbers(quick):
    out, summary = quick
    for preset in PRESETS:
        s = experiment(summary, "timing", preset)
        robots = {"paper": {"kuka"}, "real": {"kuka", "icub"}}[preset]
        assert {r["robot"] for r in s["rows"]} == robots
        for robot in robots:
            counts = {r["n_tasks"] for r in s["rows"] if r["robot"] == robot}
            assert counts == (set(range(1, 6)) if robot == "kuka" else set(range(1, 8)))
        for r in s["rows"]:
            assert np.isfinite(r["mean_ms"]) and r["mean_ms"] > 0 and r["std_ms"] >= 0
        refs = {p["robot"]: p["paper_mean_ms"] for p in s["paper_comparison"]}
        assert refs == {"kuka": 2.7, "icub": 88.0} if preset == "real" else refs == {"kuka": 2.7}
    report = (out / "report.md").read_text()
    assert "| 2.7 |" in report and "| 88 |" in report


# ---------------------------------------------------------------------------------------- outputs
def test_outputs_figures_data_report(quick):
    out, summary = quick
    assert set(summary["experiments"]) == set(EXPERIMENTS)
    for name, exp in summary["experiments"].items():
        assert set(exp["presets"]) == set(PRESETS), name
        assert exp["checks"], name
        for fig in exp["figures"]:
            data = (out / fig).read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, fig
    report = (out / "report.md").read_text()
    for exp in summary["experiments"].values():
        for c in exp["checks"]:
            assert c["claim"] in report
        for fig in exp["figures"]:
            assert f"]({fig})" in report
    assert "Where ours differs from the paper" in report
    saved = json.loads((out / "results.json").read_text())
    assert (
        saved["experiments"]["nonstrict"]["presets"]["paper"]["rows"]
        == summary["experiments"]["nonstrict"]["presets"]["paper"]["rows"]
    )
    csvs = sorted(p.name for p in (out / "data").glob("*.csv"))
    assert len(csvs) == 2 * (3 + 1 + 1 + 3)  # switching 3 runs, lemniscate 1, force 1, non-strict 3


def test_every_check_of_the_quick_run_passes(quick):
    _, summary = quick
    failed = [c for e in summary["experiments"].values() for c in e["checks"] if not c["passed"]]
    # The section 7 checks compare with the paper's C++ timings; every other claim must hold.
    assert [c["claim"] for c in failed if "section 7" not in c["claim"]] == []


# ---------------------------------------------------------------------------------------- CLI and helpers
def test_cli_help_lists_the_experiments(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "ghc_gym.cli", "reproduce", "--help"],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,  # the installed package, not the checkout's sources
    ).stdout
    for name in EXPERIMENTS:
        assert name in out
    assert "--quick" in out and "--out" in out


def test_cli_rejects_unknown_experiments_and_bad_arguments(tmp_path):
    from ghc_gym.cli import main

    with pytest.raises(SystemExit):
        main(["reproduce", "nonsense", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="not installed"):
        main(["reproduce", "--solver", "nosuchsolver", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="--jobs"):
        main(["reproduce", "--jobs", "0", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="phase_duration must exceed 2.5 s"):
        main(["reproduce", "--phase", "1.5", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="presets must be"):
        Settings.make(presets=("bogus",))
    with pytest.raises(ValueError, match="timestep"):
        Settings.make(timestep=0.0)
    with pytest.raises(TypeError):
        Settings.make(not_a_setting=1)
    with pytest.raises(ValueError, match="unknown experiments"):
        reproduce(["nonsense"], tmp_path, Settings.make(quick=True))
    with pytest.raises(ValueError, match="workers"):
        reproduce(None, tmp_path, Settings.make(quick=True), workers=0)


def test_progress_bar_reports_every_tenth_off_a_terminal():
    stream = io.StringIO()
    bar = ProgressBar(1000, "run", stream=stream)
    for _ in range(100):
        bar.update(10)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11  # 0 %, 10 %, ..., 100 %
    assert "100%" in lines[-1] and "#" * 30 in lines[-1]
    silent = io.StringIO()
    ProgressBar(10, stream=silent, enabled=False).update(5)
    assert silent.getvalue() == ""
