"""`clutch-damper fmu`: build the FMU from the parameter set (pythonfmu's builder)."""

from __future__ import annotations

import json
import tempfile
import zipfile
from pathlib import Path

from ..model.parameters import Parameters

# the physical parameters a user changes, exposed as FMI parameters with the file's values as
# starts; with the stages' inertias, stiffnesses and dampings (driveline.*: ``exposed``)
EXPOSED = (
    "arc_spring.radius_m", "arc_spring.arc_angle_rad", "arc_spring.mass_kg", "arc_spring.rate_n_per_m",
    "arc_spring.damping_ns_per_m", "friction.static_coefficient", "friction.kinetic_coefficient",
    "friction.stribeck_velocity_m_per_s", "friction.stiffness_per_m", "friction.damping_s_per_m",
    "vehicle.mass_kg", "vehicle.tyre_radius_m", "road.rolling_resistance_coefficient",
    "road.drag_area_m2", "road.grade_rad", "paper_step.initial_vehicle_speed_m_per_s", "integrator.time_step_s",
)


def exposed(params: Parameters) -> tuple[str, ...]:
    """EXPOSED and the stages' real-valued keys of ``params`` (driveline.<name>.inertia_kg_m2 ...)."""
    stages = tuple(k for k, value in params.values.items() if k.startswith("driveline.") and isinstance(value, float))
    return EXPOSED[:10] + stages + EXPOSED[10:]


SLAVE = Path(__file__).with_name("powertrain_slave.py")


DAMPER_ONLY = tuple(k for k in EXPOSED if k.split(".")[0] in ("arc_spring", "friction", "integrator"))


FMI3_IMPORTS = ("from pythonfmu3 import DefaultExperiment, Fmi3Causality as Causality, Fmi3Initial as Initial, Fmi3Slave, "
                "Fmi3Slave as Slave, Fmi3Variability as Variability, Int32 as Integer, Float64 as Real  # FMI-3")


def build_fmu(params: Parameters, out: Path, communication_step_s: float = 1e-3, damper_only: bool = False,
              fmi_version: int = 2) -> Path:
    """ClutchDamper.fmu (or, ``damper_only``, ClutchDamperOnly.fmu: both flange speeds in,
    both torques out) in ``out`` for ``params`` (J fixed at build: FMI 2.0 has no structural
    parameters)."""
    if fmi_version == 3:
        from pythonfmu3.builder import FmuBuilder
    else:
        from pythonfmu.builder import FmuBuilder

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "clutch_damper_fmu.py"
        text = SLAVE.read_text(encoding="utf-8")
        if fmi_version == 3:
            # pythonfmu3's builder finds the class by its literal base name
            lines = [FMI3_IMPORTS if line.endswith("# FMI-2  # noqa: E501") else
                     line.replace("class ClutchDamper(Slave):", "class ClutchDamper(Fmi3Slave):")
                     for line in text.splitlines()]
            text = "\n".join(lines) + "\n"
        script.write_text(text, encoding="utf-8")
        config = Path(tmp) / "fmu_config.json"
        initial_speed = params["paper_step.initial_vehicle_speed_m_per_s"] / params["vehicle.tyre_radius_m"] * \
            params.overall_ratio(params["paper_step.gear"])
        config.write_text(json.dumps({"elements": params.elements, "initial_gear": int(params["paper_step.gear"]),
                                      "nested": [[spring.name, spring.elements] for spring in params.nested_springs],
                                      "communication_step_s": communication_step_s,
                                      "variant": "damper" if damper_only else "powertrain",
                                      "initial_speed_rad_per_s": initial_speed,
                                      "parameters": {k: float(params[k]) for k in
                                                     (DAMPER_ONLY if damper_only else exposed(params))},
                                      # the whole set it was built from (its stage list, config/dmf.yaml's
                                      # too): the exposed parameters are laid over it at initialisation
                                      "base_parameters": params.as_ros_yaml()},
                                     indent=1))
        fmu = Path(FmuBuilder.build_FMU(script, dest=out, project_files=[config]))
    replace_linux_binary(fmu, fmi_version)
    return fmu


LINUX_BINARIES = {2: "binaries/linux64/", 3: "binaries/x86_64-linux/"}  # FMI 2.0's and 3.0's platform folders


def replace_linux_binary(fmu: Path, fmi_version: int = 2) -> None:
    """The FMU's Linux binary becomes the project's own (native/fmi_python.c): pythonfmu 0.7.0's
    and pythonfmu3 0.3.4's release their interpreter holder twice at exit and abort the host
    (doc/fmu.md).  The Windows binary stays theirs (it cannot be compiled here)."""
    from .native import fmi_library

    library = fmi_library().read_bytes()
    folder = LINUX_BINARIES[fmi_version]
    with zipfile.ZipFile(fmu) as old:
        entries = [(info, old.read(info.filename)) for info in old.infolist()]
    binaries = [info.filename for info, _ in entries if info.filename.startswith(folder)
                and info.filename.endswith(".so")]
    if len(binaries) != 1:
        raise RuntimeError(f"{fmu}: expected one {folder}*.so, found {binaries}")
    partial = fmu.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as new:
        for info, data in entries:
            new.writestr(info, library if info.filename == binaries[0] else data)
    partial.replace(fmu)
