"""Closed-loop studies (issue 22): each case's plant run in closed loop (in process) by controllers
designed on the nominal plant, as production would ship one calibration for every damper built.

A study file's ``closed_loop`` section::

    closed_loop:
      controllers: [anti_jerk, designed]   # control.controllers.LAWS
      profiles: [tip_in, tip_in_shift]     # control.controllers.PROFILES
      period_ticks: 1

The metrics per controller and profile, as columns ``<controller>.<profile>.<metric>``:

- ``tip_in`` (0.6 s): the peak damper torque, the time to 90 % of the demand, the residual peak
  to peak from 0.3 s (`control.closed_loop.tip_in_metrics`), the final damper torque;
- ``tip_in_shift`` (1.6 s, shift 3 -> 4 at 0.4 s): the largest tick-to-tick step of the damper
  torque from the shift request on, the peak from then on, the peak to peak over the last 0.2 s;
- both: ``saturated_s``, the longest stretch with the engine torque at its limit, and
  ``unstable`` (1 or 0): the run diverged, or the damper torque's peak to peak over the last
  0.1 s exceeds 1 N*m and 1.1 times that over the 0.1 s before (a growing oscillation).
"""

from __future__ import annotations

import json
import math

import numpy as np

DURATIONS_S = {"tip_in": 0.6, "tip_in_shift": 1.6}
SHIFT_TIME_S = 0.4
LOOP_METRICS = {
    "tip_in": ("peak_damper_torque_nm", "time_to_90_percent_s", "residual_peak_to_peak_nm", "final_damper_torque_nm",
               "saturated_s", "unstable"),
    "tip_in_shift": ("shift_torque_step_nm", "shift_peak_damper_torque_nm", "shift_residual_peak_to_peak_nm",
                     "saturated_s", "unstable"),
}
GROWING = 1.1  # unstable: the last 0.1 s's peak to peak over the 0.1 s before's ...
GROWING_FLOOR_NM = 1.0  # ... and above this


def columns(controllers, profiles, metrics=None) -> list[str]:
    """The study's metric columns, ``<controller>.<profile>.<metric>``."""
    return [f"{c}.{p}.{m}" for c in controllers for p in profiles for m in LOOP_METRICS[p]
            if metrics is None or m in metrics]


def _longest_at_limit(applied: np.ndarray, limit: float, tick_s: float) -> float:
    at = np.abs(applied) >= limit * (1.0 - 1e-12)
    longest = run = 0
    for flag in at:
        run = run + 1 if flag else 0
        longest = max(longest, run)
    return longest * tick_s


def _growing(time_s: np.ndarray, torque: np.ndarray) -> bool:
    end = time_s[-1]
    last = torque[time_s > end - 0.1]
    before = torque[(time_s > end - 0.2) & (time_s <= end - 0.1)]
    return bool(np.ptp(last) > GROWING_FLOOR_NM and np.ptp(last) > GROWING * np.ptp(before))


def loop_metrics(run, profile: str, limit_nm: float, step_time_s: float, demand_nm: float) -> dict[str, float]:
    from ..control.closed_loop import tip_in_metrics

    t, torque = run.time_s, run.damper_torque_pump_side_nm
    tick = float(t[1] - t[0])
    out = {"saturated_s": _longest_at_limit(run.applied_engine_torque_nm, limit_nm, tick),
           "unstable": float(not np.isfinite(torque).all() or _growing(t, torque))}
    if profile == "tip_in":
        m = tip_in_metrics(run, step_time_s, demand_nm)
        out.update({k: m[k] for k in ("peak_damper_torque_nm", "time_to_90_percent_s", "residual_peak_to_peak_nm",
                                      "final_damper_torque_nm")})
    else:
        after = t >= SHIFT_TIME_S
        out["shift_torque_step_nm"] = float(np.abs(np.diff(torque))[after[1:]].max())
        out["shift_peak_damper_torque_nm"] = float(torque[after].max())
        out["shift_residual_peak_to_peak_nm"] = float(np.ptp(torque[t >= t[-1] - 0.2]))
    return out


_controllers: dict = {}


def _controller(nominal, law: str, profile: str, period_ticks: int, schedule_json: str | None):
    """The controller of the nominal plant (built once per worker and reused: its gains do not
    depend on the case), reset before each run."""
    from ..control.controllers import DrivelineController, demand_profile
    from ..control.design import schedule_from_json

    key = (json.dumps(dict(nominal.values), sort_keys=True, default=str), law, profile, period_ticks, schedule_json)
    if key not in _controllers:
        schedule = schedule_from_json(schedule_json, "the study's schedule") if law == "designed" else None
        period_s = period_ticks / nominal["publish_rate_hz"]
        _controllers[key] = DrivelineController(nominal, law, period_s, profile=demand_profile(
            nominal, profile, SHIFT_TIME_S), schedule=schedule)
    controller = _controllers[key]
    controller.reset()
    return controller


def run_loop_case(nominal, plant, loop: dict) -> dict[str, float]:
    """Every controller on every profile for this case's ``plant``; the metrics by column name.
    A run that diverges counts as unstable, its other metrics NaN."""
    from ..control.closed_loop import run_closed_loop

    row: dict[str, float] = {}
    step_time, demand = nominal["paper_step.step_time_s"], nominal["paper_step.engine_torque_after_nm"]
    for law in loop["controllers"]:
        for profile in loop["profiles"]:
            prefix = f"{law}.{profile}."
            controller = _controller(nominal, law, profile, loop["period_ticks"], loop.get("schedule_json"))
            try:
                run = run_closed_loop(plant, controller, loop["period_ticks"], DURATIONS_S[profile])
            except RuntimeError:  # the plant reset itself: diverged
                row.update({prefix + m: math.nan for m in LOOP_METRICS[profile]})
                row[prefix + "unstable"] = 1.0
                continue
            values = loop_metrics(run, profile, plant["max_engine_torque_nm"], step_time, demand)
            row.update({prefix + k: v for k, v in values.items()})
    return row


def gears_of(nominal, profiles) -> list[int]:
    """The gears the profiles drive in (the designed controller needs a design for each)."""
    from ..control.controllers import demand_profile

    return sorted({g for p in profiles for g in demand_profile(nominal, p, SHIFT_TIME_S).gears if g != 0})


# --- the study's summary ---------------------------------------------------------------------
SATURATION_LIMIT_S = 0.05  # issue 22: no case saturated for longer than this
PERCENTILES = (50.0, 95.0)


def summary(table: dict, controllers, profiles, varied: list[str]) -> dict:
    """Per controller, profile and metric: median, 95th percentile, max (the finished cases); the
    cases unstable or saturated longer than SATURATION_LIMIT_S; the worst case by peak torque."""
    ok = np.array([s == "ok" for s in table["status"]])
    out: dict = {"cases": int(ok.sum()), "controllers": {}}
    for law in controllers:
        entry: dict = {}
        for profile in profiles:
            prefix = f"{law}.{profile}."
            stats = {}
            for metric in LOOP_METRICS[profile]:
                values = np.array([np.nan if v is None else v for v in table[prefix + metric]], dtype=float)[ok]
                finite = values[np.isfinite(values)]
                stats[metric] = {f"p{p:g}": float(np.percentile(finite, p)) if finite.size else math.nan
                                 for p in PERCENTILES}
                stats[metric]["max"] = float(finite.max()) if finite.size else math.nan
            unstable = np.array(table[prefix + "unstable"], dtype=float)[ok]
            saturated = np.array(table[prefix + "saturated_s"], dtype=float)[ok]
            peak_key = prefix + ("peak_damper_torque_nm" if profile == "tip_in" else "shift_torque_step_nm")
            peaks = np.array([np.nan if v is None else v for v in table[peak_key]], dtype=float)
            worst = int(np.nanargmax(np.where(ok, peaks, np.nan))) if np.isfinite(peaks[ok]).any() else None
            entry[profile] = {
                "metrics": stats, "unstable_cases": int(np.nansum(unstable)),
                "saturated_over_limit_cases": int(np.sum(saturated > SATURATION_LIMIT_S)),
                "worst_case": None if worst is None else {
                    "case_id": table["case_id"][worst], "by": peak_key, "value": float(peaks[worst]),
                    **{k: table[k][worst] for k in varied}}}
        out["controllers"][law] = entry
    return out


LABELS = {"peak_damper_torque_nm": "peak [N·m]", "time_to_90_percent_s": "90 % [s]",
          "residual_peak_to_peak_nm": "residual [N·m]", "final_damper_torque_nm": "final [N·m]",
          "shift_torque_step_nm": "shift: largest step [N·m]", "shift_peak_damper_torque_nm": "shift: peak [N·m]",
          "shift_residual_peak_to_peak_nm": "shift: p-p last 0.2 s [N·m]"}


def summary_markdown(result: dict) -> str:
    """The summary as tables: a row per controller, median / 95th percentile / max per metric."""
    lines = [f"{result['cases']} cases.", ""]
    controllers = list(result["controllers"])
    for profile in next(iter(result["controllers"].values())):
        metrics = [m for m in LOOP_METRICS[profile] if m in LABELS]
        lines.append(f"**{profile}** (median / 95th percentile / max)")
        lines.append("")
        lines.append("| controller | " + " | ".join(LABELS[m] for m in metrics) + " | unstable | saturated > 50 ms |")
        lines.append("|---" * (len(metrics) + 3) + "|")
        for law in controllers:
            e = result["controllers"][law][profile]
            cells = [" / ".join(f"{e['metrics'][m][k]:.3g}" for k in ("p50", "p95", "max")) for m in metrics]
            lines.append(f"| {law} | " + " | ".join(cells) + f" | {e['unstable_cases']} | "
                         f"{e['saturated_over_limit_cases']} |")
        lines.append("")
        for law in controllers:
            w = result["controllers"][law][profile]["worst_case"]
            if w:
                values = ", ".join(f"{k} = {v:.4g}" for k, v in w.items() if k not in ("case_id", "by", "value"))
                lines.append(f"- worst for {law} ({w['by'].split('.')[-1]} {w['value']:.2f}): {values}")
        lines.append("")
    return "\n".join(lines)


COLORS = {"open_loop": "0.55", "anti_jerk": "tab:orange", "designed": "tab:blue", "feedback": "tab:green",
          "shaping": "tab:red"}  # as the step-response figures have them


def distribution_figure(table: dict, controllers, profiles, path) -> object:
    """Histograms of each metric, the controllers overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = np.array([s == "ok" for s in table["status"]])
    panels = [(p, m) for p in profiles for m in LOOP_METRICS[p] if m in LABELS]
    cols = 4
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 2.8 * rows), squeeze=False)
    for ax, (profile, metric) in zip(axes.ravel(), panels):
        for law in controllers:
            color = COLORS.get(law, "tab:green")
            v = np.array([np.nan if x is None else x for x in table[f"{law}.{profile}.{metric}"]], dtype=float)[ok]
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=30, alpha=0.55, color=color, label=law)
                ax.axvline(np.percentile(v, 95), color=color, lw=1, ls="--")
        ax.set_title(f"{profile}: {LABELS[metric]}", fontsize=9)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{int(ok.sum())} plants, the nominal plant's controllers (dashed: 95th percentile)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
