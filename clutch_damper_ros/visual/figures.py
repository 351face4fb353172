"""Matplotlib figures like the paper's Figs. 6-10 (headless: Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..model.simulation import Result, published_bodies  # noqa: E402

RAD_S_TO_RPM = 30.0 / np.pi
_NOTE = "parameters: plausible passenger car, calibrated to the paper's 145 N·m (doc/parameters.md)"


def parameters_note(params) -> str:
    """The footnote of a figure of a run with ``params``: the default's calibration, or the file."""
    name = Path(params.source).name
    if name in ("default.yaml", "<defaults>"):
        return _NOTE
    return f"parameters: {name} (each value's source beside it in the file)"


def _finish(fig, path: Path, note: str = _NOTE) -> Path:
    fig.text(0.01, 0.005, note, fontsize=6, color="0.4")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def speeds_figure(result: Result, path: Path) -> Path:
    """Fig. 6: the six angular speeds, referred to the engine side by the gear ratio."""
    fig, ax = plt.subplots(figsize=(7, 4))
    # wheels referred to the engine by the gear engaged (held through a shift's neutral)
    ratio = result.overall_ratio.copy()
    engaged = np.flatnonzero(ratio != 0.0)
    if engaged.size:
        ratio = ratio[engaged[np.clip(np.searchsorted(engaged, np.arange(ratio.size), side="right") - 1, 0, None)]]
    ratio[ratio == 0.0] = 1.0
    names, columns = published_bodies(result.params.driveline)
    for k, (name, column) in enumerate(zip(names[:6], columns)):  # the default's six
        scale = RAD_S_TO_RPM * (ratio if k >= 3 else 1.0)
        ax.plot(result.time_s, result.speeds_rad_per_s[:, column] * scale, label=name + (" (x G)" if k >= 3 else ""))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [rpm], wheels and vehicle times G")
    ax.set_title("Angular speeds of the six inertias (cf. paper Fig. 6)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _finish(fig, path, parameters_note(result.params))


def torque_figure(result: Result, path: Path) -> Path:
    """Fig. 7: damper torque on both sides, with the engine torque."""
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(result.time_s, result.damper_torque_pump_side_nm, label="damper torque, pump side [N·m]")
    ax.plot(result.time_s, result.damper_torque_turbine_side_nm, label="damper torque, turbine side [N·m]", lw=0.8)
    ax.plot(result.time_s, result.engine_torque_nm, "k--", label="engine torque [N·m]", lw=0.8)
    i = int(np.argmax(result.damper_torque_pump_side_nm))
    ax.annotate(f"peak {result.damper_torque_pump_side_nm[i]:.1f} N·m", (result.time_s[i], result.damper_torque_pump_side_nm[i]),
                xytext=(10, -20), textcoords="offset points", arrowprops={"arrowstyle": "->"})
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N·m]")
    ax.set_title("Torque through the clutch damper (cf. paper Fig. 7)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _finish(fig, path, parameters_note(result.params))


def elements_figure(result: Result, path: Path, snapshots: list | None = None) -> Path:
    """Fig. 8: element displacements over time, and along the spring at chosen instants.

    ``snapshots`` (decimation.Snapshot) for a decimated long run; else half-way to the peak, the
    peak and the end, from the rows.  The title states the run's own compression evenness at
    the peak (analysis.compression_evenness)."""
    from ..analyses.measures import compression_evenness

    from ..model.nested_springs import CoilLayout

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    J = result.params.elements if result.params["damper.model"] == "discrete" else result.elements  # the outer spring's
    layout = CoilLayout.of(result.params) if result.elements > J else None  # nested springs' coils after the outer's
    x_mm = result.element_displacement_m * 1e3
    for i in range(J):
        left.plot(result.time_s, x_mm[:, i], lw=0.8, label=f"element {i + 1}" if J <= 10 else None)
    left.set_xlabel("time [s]")
    left.set_ylabel("displacement x_i [mm]")
    left.set_title("Element displacements (cf. paper Fig. 8)")
    if J <= 10:
        left.legend(fontsize=6, ncol=2)
    left.grid(alpha=0.3)
    R = result.params["arc_spring.radius_m"]
    if snapshots is None:
        from ..analyses.decimation import Snapshot

        i_peak = int(np.argmax(result.damper_torque_pump_side_nm))
        snapshots = [Snapshot(label, float(result.time_s[row]), float(result.windup_rad[row]),
                              result.element_displacement_m[row], float(result.damper_torque_pump_side_nm[row]))
                     for row, label in ((i_peak // 2, "half-way to the peak"), (i_peak, "at the peak torque"),
                                        (-1, "end of run"))]
    positions = np.arange(0, J + 2)
    consistent = result.params.consistent
    for snap in snapshots:
        x_wind = R * snap.windup_rad * 1e3
        ends = (max(x_wind, 0.0), min(x_wind, 0.0)) if consistent else (x_wind, 0.0)
        profile = np.concatenate(([ends[0]], snap.element_displacement_m[:J] * 1e3, [ends[1]]))
        line, = right.plot(positions, profile, marker="o", ms=3, label=f"t = {snap.time_s:.3f} s, {snap.label}")
        if layout is not None:  # the nested coils where they sit inside the outer ones
            right.plot(layout.places[J:], snap.element_displacement_m[J:] * 1e3, ls="none", marker="x", ms=3,
                       color=line.get_color())
    peak = max(snapshots, key=lambda s: s.damper_torque_pump_side_nm)
    near, far = compression_evenness(peak.element_displacement_m[:J], peak.windup_rad, R, consistent)
    right.set_xlabel("position along the spring (0 = pump end, J+1 = turbine end)"
                     + ("\nx: the nested coils, where they sit inside" if layout is not None else ""))
    right.set_ylabel("displacement [mm]")
    right.set_title(f"Along the spring at the peak (t = {peak.time_s:.3f} s): segment compression\n"
                    f"far end {far:.0%}, loaded end {near:.0%} of the mean (linear: 100 %)", fontsize=10)
    right.legend(fontsize=7)
    right.grid(alpha=0.3)
    return _finish(fig, path, parameters_note(result.params))


def hysteresis_figure(loops: list[dict], path: Path) -> Path:
    """Figs. 9-10: torque against wind-up, one curve per model and engine speed."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for loop in loops:
        ax = axes[0] if loop["model"] == "discrete" else axes[1]
        ax.plot(np.degrees(loop["windup_rad"]), loop["torque_nm"], lw=1.0,
                label=f"{loop['engine_speed_rpm']:.0f} rpm, {loop['loop_area_j']:.1f} J, shape {loop['shape_ratio']:.2f}")
    for ax, title in zip(axes, ("discrete model (cf. Fig. 9)", "conventional model (cf. Fig. 10)")):
        ax.set_xlabel("wind-up angle theta_p - theta_t [deg]")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("damper torque, pump side [N·m]")
    return _finish(fig, path)


def closed_loop_figure(open_loop, closed_loop, params, label: str, path: Path) -> Path:
    """Open loop against closed loop on the same axes: the damper torque, and the engine and
    wheel speeds (wheels referred to the engine by the gear ratio, so the shuffle shows)."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ratio = params.overall_ratio(params["paper_step.gear"]) or 1.0
    for run, name, style in ((open_loop, "open loop", "--"), (closed_loop, f"closed loop ({label})", "-")):
        top.plot(run.time_s, run.damper_torque_pump_side_nm, style, label=f"damper torque, {name}")
        top.plot(run.time_s, run.applied_engine_torque_nm, style, lw=0.8, alpha=0.6, label=f"engine torque, {name}")
        bottom.plot(run.time_s, run.speeds_rad_per_s[:, 0] * RAD_S_TO_RPM, style, label=f"engine, {name}")
        wheels = 0.5 * (run.speeds_rad_per_s[:, 3] + run.speeds_rad_per_s[:, 4])
        bottom.plot(run.time_s, wheels * ratio * RAD_S_TO_RPM, style, label=f"wheels x G, {name}")
    top.set_ylabel("torque [N·m]")
    top.set_title("Tip-in: open loop against closed loop")
    bottom.set_ylabel("speed [rpm]")
    bottom.set_xlabel("time [s]")
    for ax in (top, bottom):
        ax.legend(fontsize=7, loc="lower right")
        ax.grid(alpha=0.3)
    return _finish(fig, path)


def campbell_figure(rpm: np.ndarray, table: dict, orders: list[float], crossings: list, gear: int,
                    mean_torque_nm: float, path: Path, note: str = _NOTE) -> Path:
    """Mode frequencies against engine speed, with the engine-order lines and the crossings
    (critical speeds) marked."""
    fig, ax = plt.subplots(figsize=(7.5, 5))
    styles = {"conventional": ("C0", "-"), "discrete sticking": ("C3", "-"), "discrete sliding": ("C2", "--")}
    top = 0.0
    for variant, freq in table.items():
        colour, line = styles.get(variant, ("k", ":"))
        for k in range(freq.shape[1]):
            ax.plot(rpm, freq[:, k], line, color=colour, marker="o", ms=2.5, label=variant if k == 0 else None)
        top = max(top, float(np.nanmax(freq)) if np.isfinite(freq).any() else 0.0)
    for order in orders:
        ax.plot(rpm, order * rpm / 60.0, color="0.5", lw=0.8)
        ax.annotate(f"order {order:g}", (rpm[-1], order * rpm[-1] / 60.0), fontsize=7, color="0.4",
                    xytext=(-40, 4), textcoords="offset points")
    for c in crossings:
        ax.plot(c.engine_speed_rpm, c.frequency_hz, "kx", ms=7)
    ax.set_ylim(0.0, 1.1 * max(top, max(orders) * rpm[-1] / 60.0))
    ax.set_xlabel("engine speed [rpm]")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title(f"Campbell diagram, gear {gear}, mean torque {mean_torque_nm:g} N·m: "
                 f"{len(crossings)} critical speeds (x)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, path, note)


def isolation_figures(sweep: dict, params, gear: int, mean_torque_nm: float, folder: Path) -> list[Path]:
    """isolation.png: transmissibility (gearbox over engine speed amplitude) against engine
    speed per order, time domain and linear, both models; order_amplitudes.png: the speed
    amplitudes at the engine, the gearbox and the wheels."""
    paths = []
    any_rows = next(iter(sweep.values()))
    orders = any_rows[0].orders
    fig, axes = plt.subplots(1, len(orders), figsize=(6.5 * len(orders), 4.2), squeeze=False)
    for k, (ax, order) in enumerate(zip(axes[0], orders)):
        for n, (variant, rows) in enumerate(sweep.items()):
            rpm = np.array([r.engine_speed_rpm for r in rows])
            ax.semilogy(rpm, [r.transmissibility()[k] for r in rows], "-o", ms=2.5, color=f"C{n}",
                        label=f"{variant}, time domain")
            if rows[0].linear_speed_amplitude_rad_per_s:
                label = "linear" if variant == "conventional" else "linear (sticking limit)"
                ax.semilogy(rpm, [r.transmissibility(linear=True)[k] for r in rows], "--", color=f"C{n}",
                            label=f"{variant}, {label}")
        ax.set_xlabel("engine speed [rpm]")
        ax.set_ylabel("gearbox / engine speed amplitude")
        ax.set_title(f"Isolation, order {order:g}, gear {gear}, mean {mean_torque_nm:g} N·m", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    paths.append(_finish(fig, folder / "isolation.png", parameters_note(params)))
    fig, axes = plt.subplots(2, len(orders), figsize=(6.5 * len(orders), 7.5), squeeze=False)
    for k, order in enumerate(orders):
        top, bottom = axes[0][k], axes[1][k]
        for n, (variant, rows) in enumerate(sweep.items()):
            rpm = np.array([r.engine_speed_rpm for r in rows])
            for point, style in (("engine", "-"), ("gearbox", "--"), ("wheels", ":")):
                top.semilogy(rpm, [r.speed_amplitude_rad_per_s[point][k] * RAD_S_TO_RPM for r in rows], style,
                             color=f"C{n}", label=f"{variant}: {point}")
            for point, style in (("engine", "-"), ("gearbox input", "--"), ("wheels", ":")):
                bottom.semilogy(rpm, [r.torque_amplitude_nm[point][k] for r in rows], style, color=f"C{n}",
                                label=f"{variant}: {point}")
        top.set_ylabel(f"order {order:g} speed amplitude [rpm]")
        top.set_title(f"Order {order:g} amplitudes, {params['engine.amplitudes_nm'][k]:g} N·m excitation", fontsize=9)
        bottom.set_ylabel(f"order {order:g} torque amplitude [N·m]")
        bottom.set_xlabel("engine speed [rpm]")
        for ax in (top, bottom):
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=6, ncol=2)
    paths.append(_finish(fig, folder / "order_amplitudes.png", parameters_note(params)))
    return paths


def fit_figures(loops: list, fitted: dict, folder: Path) -> list[Path]:
    """loops_fitted.png: each loop's last cycle, measured against the fitted model(s);
    residuals.png: model minus measured over time.  ``fitted``: label -> list of model torques
    at the measured instants, one per loop."""
    fig, axes = plt.subplots(1, len(loops), figsize=(4.5 * len(loops), 4), squeeze=False)
    fig2, axes2 = plt.subplots(len(loops), 1, figsize=(8, 2.2 * len(loops)), squeeze=False)
    for k, loop in enumerate(loops):
        rows = loop.last_cycle()
        ax = axes[0][k]
        ax.plot(np.degrees(loop.windup_rad[rows]), loop.torque_nm[rows], ".", ms=2, color="0.4", label="measured")
        for n, (label, torques) in enumerate(fitted.items()):
            ax.plot(np.degrees(loop.windup_rad[rows]), torques[k][rows], "-", lw=1.2, color=f"C{n}", label=label)
            axes2[k][0].plot(loop.time_s, torques[k] - loop.torque_nm, lw=0.6, color=f"C{n}", label=label)
        ax.set_title(f"{loop.engine_speed_rpm:.0f} rpm", fontsize=9)
        ax.set_xlabel("wind-up [deg]")
        ax.grid(alpha=0.3)
        axes2[k][0].set_ylabel(f"{loop.engine_speed_rpm:.0f} rpm\nresidual [N·m]", fontsize=8)
        axes2[k][0].grid(alpha=0.3)
    axes[0][0].set_ylabel("damper torque [N·m]")
    axes[0][0].legend(fontsize=7)
    axes2[0][0].legend(fontsize=7)
    axes2[-1][0].set_xlabel("time [s]")
    return [_finish(fig, folder / "loops_fitted.png"), _finish(fig2, folder / "residuals.png")]


def clutch_figure(result: Result, path: Path, engine_max_torque_nm: float | None = None) -> Path:
    """A run with the clutch slipping (a launch, doc/model.md s8): speeds, slip, torques and the
    clutch's energy."""
    t = result.time_s
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    ax = axes[0]
    ax.plot(t, result.crank_speed_rad_per_s * RAD_S_TO_RPM, label="engine (crank)")
    ax.plot(t, result.speeds_rad_per_s[:, 0] * RAD_S_TO_RPM, label="clutch disc (damper input)")
    ax.plot(t, result.speeds_rad_per_s[:, 1] * RAD_S_TO_RPM, label="hub + input shaft")
    ax.plot(t, result.speeds_rad_per_s[:, 5] * RAD_S_TO_RPM * np.where(result.overall_ratio != 0.0,
                                                                        result.overall_ratio, np.nan),
            label="vehicle (x G)")
    ax.set_ylabel("speed [rpm]")
    ax.legend(fontsize=7, loc="upper left")
    locked = np.flatnonzero(np.diff(result.clutch_locked) > 0.5)
    for k in locked:
        for a in axes:
            a.axvline(t[k + 1], color="0.6", lw=0.8, ls=":")
    ax = axes[1]
    ax.plot(t, result.engine_torque_nm, label="engine (net)")
    ax.plot(t, result.clutch_torque_nm, label="clutch")
    ax.plot(t, result.damper_torque_pump_side_nm, label="damper, disc side")
    if engine_max_torque_nm is not None:
        ax.axhline(engine_max_torque_nm, color="0.5", lw=0.8, ls="--", label=f"engine maximum {engine_max_torque_nm:g} N·m")
    ax.set_ylabel("torque [N·m]")
    ax.legend(fontsize=7, loc="upper left")
    ax = axes[2]
    ax.plot(t, result.ledger["clutch_heat_j"] * 1e-3, color="C3", label="clutch energy")
    ax.set_ylabel("clutch energy [kJ]", color="C3")
    twin = ax.twinx()
    twin.plot(t, result.clutch_slip_rad_per_s * RAD_S_TO_RPM, color="C4", lw=0.9, label="slip")
    twin.set_ylabel("slip [rpm]", color="C4")
    ax.set_xlabel("time [s]" + ("; dotted: the clutch locks" if locked.size else ""))
    return _finish(fig, path, parameters_note(result.params))


def dmf_figure(found, isolation: dict[str, list[tuple[float, float]]], path: Path) -> Path:
    """A DMF's slow stroke with its configured stage lines (analyses/characteristic.py), and the
    gearbox input's 2nd-order speed amplitude against engine speed per installation (doc/dmf.md)."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    left.plot(np.degrees(found.windup_rad), found.torque_nm, lw=1.0, label="slow stroke (100 rpm, 0.2 Hz)")
    edges = [0.0] + [a for a in (found.free_angle_rad, found.stop_angle_rad) if np.isfinite(a)]
    torque = 0.0
    for (lo, hi), rate in zip(zip(edges[:-1], edges[1:]), found.configured):
        left.plot(np.degrees([lo, hi]), [torque, torque + rate * (hi - lo)], "k--", lw=0.8)
        torque += rate * (hi - lo)
    left.plot([], [], "k--", lw=0.8, label="configured stage rates")
    left.set_ylim(-0.05 * torque, 1.6 * torque)  # the end stop's steep line leaves the top
    left.set_xlabel("twist [deg]")
    left.set_ylabel("spring torque [N·m]")
    left.set_title("characteristic")
    left.legend()
    for name, rows in isolation.items():
        rpm, amplitude = zip(*rows)
        right.plot(rpm, amplitude, "o-", label=name)
    right.set_xlabel("engine speed [rpm]")
    right.set_ylabel("gearbox input, 2nd order [rpm]")
    right.set_title("isolation (time domain)")
    right.legend()
    return _finish(fig, path, "config/dmf.yaml against config/default.yaml: the same engine, excitation and car "
                              "(doc/dmf.md)")


def dmf_passage_figure(loops: list[dict], starts: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> Path:
    """A DMF's bench loops at each speed (rows of measure_dmf.loops: rpm, windup_rad, torque_nm)
    and the engine start's twist against time per variant (doc/dmf.md)."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    for row in loops:
        left.plot(np.degrees(row["windup_rad"]), row["torque_nm"], lw=1.0, label=f"{row['rpm']:.0f} rpm")
    left.set_xlabel("twist [deg]")
    left.set_ylabel("damper torque [N·m]")
    left.set_title("loops against speed (bench, 2 Hz)")
    left.legend(fontsize=8)
    for name, (t, twist) in starts.items():
        right.plot(t, np.degrees(twist), lw=1.0, label=name)
    right.set_xlabel("time [s]")
    right.set_ylabel("twist [deg]")
    right.set_title("engine start: the resonance passage")
    right.legend(fontsize=8)
    return _finish(fig, path, "config/dmf.yaml (the plate on unless said) and config/default.yaml (doc/dmf.md)")

