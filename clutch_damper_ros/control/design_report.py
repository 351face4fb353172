"""What `clutch-damper design-controller` writes: the gain schedule and its report (no ROS import).

Per gear: the plant's and the closed loop's poles, the loop's margins, and the tip-in three ways:
the designed loop on its own reduced model (the linear prediction), the designed loop on the
nonlinear plant (in process, the same loop as lockstep), and today's anti-jerk controller on the
nonlinear plant.  The tip-in of each gear is the paper's (paper_step.*: 0 -> 100 N*m at 0.05 s)
from the design's operating speed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..model.parameters import Parameters
from .closed_loop import run_closed_loop, tip_in_metrics
from .controllers import DrivelineController
from .design import GainSchedule, design_schedule
from .loop_checks import linear_tip_in, loop_margins

SETTLING_BAND = 0.02  # settled: within 2 % of the demand from then on
AGREEMENT = 0.10  # the linear prediction's peak and settling time against the nonlinear loop's


def settling_time_s(time_s: np.ndarray, torque_nm: np.ndarray, step_time_s: float, demand_nm: float,
                    band: float = SETTLING_BAND) -> float:
    """Time from the step until the torque stays within ``band`` x demand of the demand."""
    outside = np.nonzero(np.abs(torque_nm - demand_nm) > band * abs(demand_nm))[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last + 1 >= time_s.size:
        return math.inf
    return float(time_s[last + 1] - step_time_s)


def gear_plant(params: Parameters, design) -> Parameters:
    """The plant for the tip-in in the design's gear, from its operating speed."""
    return params.with_overrides({"paper_step.gear": design.gear,
                                  "paper_step.initial_vehicle_speed_m_per_s": design.vehicle_speed_m_per_s})


def tip_in_comparison(params: Parameters, schedule: GainSchedule, gear: int, period_ticks: int,
                      duration_s: float) -> dict:
    """The gear's tip-in: linear prediction, designed and anti-jerk loops on the nonlinear plant."""
    design = schedule.gears[gear]
    plant = gear_plant(params, design)
    step_time, before, after = (plant["paper_step.step_time_s"], plant["paper_step.engine_torque_before_nm"],
                                plant["paper_step.engine_torque_after_nm"])
    linear = linear_tip_in(design, before, after, step_time, duration_s, limit_nm=plant["max_engine_torque_nm"])
    runs = {law: run_closed_loop(plant, DrivelineController(plant, law, design.period_s, schedule=schedule),
                                 period_ticks, duration_s) for law in ("designed", "anti_jerk", "open_loop")}
    out = {"linear": {"peak_damper_torque_nm": float(linear.damper_torque_nm.max()),
                      "settling_time_s": settling_time_s(linear.time_s, linear.damper_torque_nm, step_time, after),
                      "largest_engine_torque_nm": float(linear.engine_torque_nm.max())},
           "series": {"linear": (linear.time_s, linear.damper_torque_nm)}}
    for law, run in runs.items():
        m = tip_in_metrics(run, step_time, after)
        m["settling_time_s"] = settling_time_s(run.time_s, run.damper_torque_pump_side_nm, step_time, after)
        m["largest_engine_torque_nm"] = float(run.applied_engine_torque_nm.max())
        out[law] = m
        out["series"][law] = (run.time_s, run.damper_torque_pump_side_nm)
    nonlinear = out["designed"]
    # peak overshoot and settling, linear against nonlinear (the peak as its rise over the demand's step)
    rise_lin = out["linear"]["peak_damper_torque_nm"] - before
    rise_non = nonlinear["peak_damper_torque_nm"] - before
    out["agreement"] = {
        "peak_relative": rise_lin / rise_non - 1.0,
        "settling_relative": (out["linear"]["settling_time_s"] / nonlinear["settling_time_s"] - 1.0
                              if nonlinear["settling_time_s"] > 0 else math.inf),
    }
    out["agreement"]["within"] = bool(abs(out["agreement"]["peak_relative"]) <= AGREEMENT
                                      and abs(out["agreement"]["settling_relative"]) <= AGREEMENT)
    out["frictionless"] = frictionless_agreement(plant, schedule, design, linear, period_ticks, duration_s,
                                                 step_time, after)
    return out


def frictionless_agreement(plant: Parameters, schedule: GainSchedule, design, linear, period_ticks: int,
                           duration_s: float, step_time_s: float, demand_nm: float) -> dict[str, float]:
    """The designed loop on the nonlinear plant without coil friction (mu = 0, what the sliding
    linearisation assumes) against the linear prediction: what the reduction and the linearisation
    leave, apart from friction.  The largest sample-by-sample difference, and the settling times."""
    bare = plant.with_overrides({"friction.static_coefficient": 0.0, "friction.kinetic_coefficient": 0.0})
    run = run_closed_loop(bare, DrivelineController(plant, "designed", design.period_s, schedule=schedule),
                          period_ticks, duration_s)
    torque = run.damper_torque_pump_side_nm[::period_ticks]  # the prediction is per period
    n = min(torque.size, linear.damper_torque_nm.size)
    settling = settling_time_s(run.time_s, run.damper_torque_pump_side_nm, step_time_s, demand_nm)
    return {"largest_difference_nm": float(np.abs(torque[:n] - linear.damper_torque_nm[:n]).max()),
            "settling_time_s": settling, "peak_damper_torque_nm": float(run.damper_torque_pump_side_nm.max()),
            "settling_relative": (settling_time_s(linear.time_s, linear.damper_torque_nm, step_time_s, demand_nm)
                                  / settling - 1.0 if settling > 0 else math.inf)}


def write_design(params: Parameters, gears, period_ticks: int, out: Path, duration_s: float = 0.6,
                 figure: bool = True, **options) -> dict:
    """Design every gear, write DIR/schedule.json, report.json, report.md (and step_responses.png)."""
    out.mkdir(parents=True, exist_ok=True)
    period_s = period_ticks / params["publish_rate_hz"]
    schedule = design_schedule(params, gears, period_s, **options)
    schedule.save(out / "schedule.json")
    report = {"period_s": period_s, "period_ticks": period_ticks, "plant": params.source, "options": options,
              "gears": {}}
    series = {}
    for gear, design in sorted(schedule.gears.items()):
        comparison = tip_in_comparison(params, schedule, gear, period_ticks, duration_s)
        series[gear] = comparison.pop("series")
        report["gears"][str(gear)] = {
            "overall_ratio": design.overall_ratio, "vehicle_speed_m_per_s": design.vehicle_speed_m_per_s,
            "states_kept": len(design.b), "measurements": design.measurements,
            "plant_poles_hz_zeta": design.open_loop_poles_hz, "closed_loop_poles_hz_zeta": design.closed_loop_poles_hz,
            "modes_left_out_below_200_hz": [f for f in design.discarded_hz if f < 200.0],
            "margins": loop_margins(design), **comparison}
    (out / "report.json").write_text(json.dumps(report, indent=1, default=_finite) + "\n", encoding="utf-8")
    (out / "report.md").write_text(report_markdown(report), encoding="utf-8")
    if figure:
        report["figure"] = str(step_response_figure(series, out / "step_responses.png",
                                                    params["paper_step.engine_torque_after_nm"]))
    return report


def _finite(x):
    return str(x)


def _poles(poles) -> str:
    return ", ".join(f"{f:.2f} Hz ζ {z:.2f}" for f, z in poles if f > 0.5)


def report_markdown(report: dict) -> str:
    lines = [f"# Designed controller: period {report['period_s'] * 1e3:g} ms", "",
             "| gear | states | plant modes | closed loop | gain margin | delay margin |",
             "|---|---|---|---|---|---|"]
    for gear, g in report["gears"].items():
        m = g["margins"]
        up = "∞" if not math.isfinite(m["gain_margin_up"]) else f"×{m['gain_margin_up']:.1f}"
        lines.append(f"| {gear} | {g['states_kept']} | {_poles(g['plant_poles_hz_zeta'])} | "
                     f"{_poles(g['closed_loop_poles_hz_zeta'])} | {up} | {m['delay_margin_s'] * 1e3:g} ms |")
    lines += ["", "Tip-in (damper torque, N·m; times in s after the step):", "",
              "| gear | linear: peak / settling | designed: peak / 90 % / settling / residual | anti-jerk: peak / 90 % / "
              "residual | open loop: peak | linear within 10 % | designed without coil friction: peak / settling / "
              "largest difference from the linear |", "|---|---|---|---|---|---|---|"]
    for gear, g in report["gears"].items():
        lin, d, a, o = g["linear"], g["designed"], g["anti_jerk"], g["open_loop"]
        lines.append(f"| {gear} | {lin['peak_damper_torque_nm']:.2f} / {lin['settling_time_s']:.3f} | "
                     f"{d['peak_damper_torque_nm']:.2f} / {d['time_to_90_percent_s']:.3f} / {d['settling_time_s']:.3f} / "
                     f"{d['residual_peak_to_peak_nm']:.2f} | {a['peak_damper_torque_nm']:.2f} / "
                     f"{a['time_to_90_percent_s']:.3f} / {a['residual_peak_to_peak_nm']:.2f} | "
                     f"{o['peak_damper_torque_nm']:.2f} | {'yes' if g['agreement']['within'] else 'no'} "
                     f"({g['agreement']['peak_relative']:+.1%} / {g['agreement']['settling_relative']:+.1%}) | "
                     f"{g['frictionless']['peak_damper_torque_nm']:.2f} / {g['frictionless']['settling_time_s']:.3f} / "
                     f"{g['frictionless']['largest_difference_nm']:.2f} |")
    return "\n".join(lines) + "\n"


def step_response_figure(series: dict, path: Path, demand_nm: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gears = sorted(series)
    fig, axes = plt.subplots(len(gears), 1, figsize=(8, 2.2 * len(gears)), sharex=True, squeeze=False)
    for ax, gear in zip(axes[:, 0], gears):
        for key, style, label in (("open_loop", dict(color="0.7", lw=1), "open loop"),
                                  ("anti_jerk", dict(color="tab:orange", lw=1), "anti-jerk"),
                                  ("designed", dict(color="tab:blue", lw=1.6), "designed"),
                                  ("linear", dict(color="k", lw=1, ls="--"), "designed, linear prediction")):
            t, torque = series[gear][key]
            ax.plot(t, torque, label=label, **style)
        ax.axhline(demand_nm, color="0.5", lw=0.5)
        ax.set_ylabel(f"gear {gear}\nT_1 [N·m]")
        ax.set_ylim(-5, 1.8 * demand_nm)
    axes[0, 0].legend(loc="lower right", fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle("Tip-in per gear: the designed loop on the nonlinear plant and on its reduced model")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
