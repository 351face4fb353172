"""The numbers the README quotes, against runs of the current default: a figure that is no
longer true fails here."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from clutch_damper_ros.benchmarks.accuracy import REFERENCE_STEP_S, bench_loop, fixed_steps
from clutch_damper_ros.control import DrivelineController, run_closed_loop, tip_in_metrics
from clutch_damper_ros.model import load_parameters
from clutch_damper_ros.inputs import paper_step
from clutch_damper_ros.runs import run_scenario

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def quoted(pattern: str) -> tuple[str, ...]:
    match = re.search(pattern, re.sub(r"\s+", " ", README))
    assert match, f"the README no longer says {pattern!r}"
    return match.groups()


@pytest.fixture(scope="module")
def params():
    return load_parameters()


def test_the_paper_run_peak(params):
    peak = run_scenario(params, paper_step(params)).stats["peak_damper_torque_nm"]
    assert quoted(r"The paper run\*\* peaks at (\d+\.\d) N·m") == (f"{peak:.1f}",)
    assert quoted(r"the damper torque peaks at (\d+\.\d) N·m") == (f"{peak:.1f}",)


def test_the_three_loop_areas_and_the_ellipse(params):
    areas = [bench_loop(params, rpm).area_j for rpm in (1000.0, 2000.0, 4000.0)]
    assert quoted(r"(\d\.\d\d), (\d\.\d\d) and (\d\.\d\d) J at 1000, 2000 and 4000 rpm") == \
        tuple(f"{a:.2f}" for a in areas)
    ellipse = bench_loop(params.with_overrides({"damper.model": "conventional"}), 2000.0).area_j
    assert quoted(r"ellipse is (\d\.\d\d) J at every speed") == (f"{ellipse:.2f}",)


def test_the_closed_loop_row(params):
    def metrics(law):
        return tip_in_metrics(run_closed_loop(params, DrivelineController(params, law, 1e-3), 1, 0.6), 0.05, 100.0)

    open_loop, anti_jerk = metrics("open_loop"), metrics("anti_jerk")
    assert quoted(r"the peak falls from (\d+\.\d) to (\d+\.\d) N·m, 90 % of the demand in (\d\.\d{3}) s, the "
                  r"residual oscillation from (\d+\.\d\d) to (\d\.\d\d) N·m") == (
        f"{open_loop['peak_damper_torque_nm']:.1f}", f"{anti_jerk['peak_damper_torque_nm']:.1f}",
        f"{anti_jerk['time_to_90_percent_s']:.3f}", f"{open_loop['residual_peak_to_peak_nm']:.2f}",
        f"{anti_jerk['residual_peak_to_peak_nm']:.2f}")


def test_the_designed_controllers_row(params):
    from clutch_damper_ros.control.design import design_schedule

    schedule = design_schedule(params, [3], 1e-3)
    m = tip_in_metrics(run_closed_loop(params, DrivelineController(params, "designed", 1e-3, schedule=schedule), 1, 0.6),
                       0.05, 100.0)
    assert quoted(r"observer on engine and wheel speed\): (\d+\.\d) N·m, (\d\.\d{3}) s, (\d\.\d\d) N·m") == (
        f"{m['peak_damper_torque_nm']:.1f}", f"{m['time_to_90_percent_s']:.3f}", f"{m['residual_peak_to_peak_nm']:.2f}")


def test_the_6000_rpm_loop_at_the_default_tolerance(params):
    reference = bench_loop(params.with_overrides(fixed_steps(REFERENCE_STEP_S)), 6000.0).area_j
    error = bench_loop(params, 6000.0).area_j / reference - 1.0
    (percent,) = quoted(r"bench loop is within (\d\.\d\d) % of a converged reference")
    assert abs(error) <= float(percent) / 100.0


def test_the_speed_is_the_integrator_pages_table():
    """Speed is not measured here (timed unit tests on a shared machine say nothing): the README's
    figures must be the ones doc/scripts/measure_speed.py printed into doc/integrator.md."""
    page = (Path(__file__).resolve().parents[1] / "doc" / "integrator.md").read_text(encoding="utf-8")

    def rtf(stepping: str, elements: int, formulation: str) -> str:
        match = re.search(rf"^\| {re.escape(stepping)} \| {elements} \| {formulation} \| (\d+) \|", page, re.M)
        assert match, f"doc/integrator.md has no speed row {stepping!r}, J = {elements}, {formulation}"
        return match.group(1)

    assert quoted(r"real-time factor (\d+) \(consistent\) and (\d+) \(paper formulation\) at J = 10, (\d+) and "
                  r"(\d+) at J = 40") == (rtf("default", 10, "consistent"), rtf("default", 10, "paper"),
                                          rtf("default", 40, "consistent"), rtf("default", 40, "paper"))
    ratios = []
    for j in (10, 40):
        match = re.search(rf"against issue 19's kernel \(2d01e59, fixed 0.25 ms\), J = {j}: the default, "
                          rf"consistent, runs at ×(\d\.\d\d) its consistent .* the default's paper formulation at "
                          rf"×(\d\.\d\d) its", page)
        assert match, f"doc/integrator.md no longer compares J = {j} with issue 19's kernel"
        ratios += match.groups()
    assert quoted(r"measured in the same run: ×(\d\.\d\d) and ×(\d\.\d\d) at J = 10, ×(\d\.\d\d) and ×(\d\.\d\d) "
                  r"at J = 40") == tuple(ratios)


def test_the_grid_is_the_integrator_pages():
    """The accuracy grid takes 10 minutes (doc/scripts/measure_error_control.py): the README's
    count, what the loops outside have in common and their areas clear of zero wind-up must be
    the page's."""
    page = (Path(__file__).resolve().parents[1] / "doc" / "integrator.md").read_text(encoding="utf-8")
    page = re.sub(r"\s+", " ", page)
    within = re.search(r"\*\*Accuracy grid\*\*: (\d+) of (\d+) bench loops within 0\.5 %", page)
    assert within, "doc/integrator.md no longer counts the grid"
    assert quoted(r"Over the grid of (\d+) bench loops") == (within.group(2),)
    assert quoted(r"(\d+) are within 0\.5 % on area and peak; the (\w+) outside") == (
        within.group(1), {1: "one", 2: "two", 3: "three", 4: "four"}[int(within.group(2)) - int(within.group(1))])
    rows = re.findall(r"\| (consistent|paper) \| (\d+) \| (0\.07|0\.2) \| (1|0\.8) \| 1/10+ \| ([-+]\d\.\d+) % \| "
                      r"([-+]\d\.\d+) % \|", page)
    assert len(rows) == int(within.group(2))
    outside = [row for row in rows if max(abs(float(row[4])), abs(float(row[5]))) > 0.5]
    assert len(outside) == int(within.group(2)) - int(within.group(1))
    assert quoted(r"the \w+ outside have a Stribeck drop and μ (0\.2)") == ("0.2",)
    assert all(row[2:4] == ("0.2", "0.8") for row in outside)
    clear = re.findall(r"\(\d\.\d standard errors\); stroke 0\.05 → 0\.3 rad: ([-+]\d\.\d\d) %", page)
    assert len(clear) == len(outside) and all(abs(float(c)) <= 0.5 for c in clear)
    assert quoted(r"clear of zero wind-up they are within too \(([-+−]\d\.\d\d), ([-+−]\d\.\d\d) and "
                  r"([-+−]\d\.\d\d) %\)") == tuple(c.replace("-", "−") for c in clear)


def test_the_launch_and_the_stall(params):
    from clutch_damper_ros.inputs.scenarios import launch, stall
    from clutch_damper_ros.model.simulation import Result
    from clutch_damper_ros.runs.runner import ScenarioRun

    run = ScenarioRun(params, launch(params), 1e-3, chunk_s=1.0)
    heat = Result.concatenate(list(run.chunks())).ledger["clutch_heat_j"][-1]
    bite = params["launch.start_s"] + 0.1 * params["launch.clutch_time_s"]  # clamp load from engagement 0.1 on
    slip_s, energy_kj = quoted(r"The default launch in 1st slips for (\d\.\d+) s and puts (\d\.\d+) kJ into the clutch")
    assert (slip_s, energy_kj) == (f"{run.clutch.log.locks[0] - bite:.3f}", f"{heat / 1e3:.3f}")
    quick = ScenarioRun(params, stall(params), 1e-3, chunk_s=1.0)
    list(quick.chunks())
    assert quoted(r"a (\d\.\d) s release without pedal stalls the engine") == (f"{params['stall.clutch_time_s']:g}",)
    assert quick.engine.state == "stalled"
