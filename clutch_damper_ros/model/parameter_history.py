"""The keys added to the parameter set after runs were recorded with it, and what a set without
them meant then (model/parameters.py validates; recording.recorder.recorded_run fills a
recorded set with these before it does)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

NODE_NAME = "clutch_damper"

# Keys added after runs were recorded with the set, and the value that gives what a set without
# them meant then: a recorded run re-simulates as it ran (recording.recorder.recorded_run).  A
# parameter file given by the user must still name every key.
ADDED_KEYS: dict[str, Any] = {
    "integrator.error_estimate": "step_doubling",  # before: every substep estimated by step doubling
    "integrator.relative_to": "damper_torque",  # before: the tolerance relative to the damper torque of the moment
    "integrator.hold_at_zero_windup": "substep",  # before: only the substep that crossed zero wind-up was held
    "integrator.bristle_estimate": "second_difference",  # before: the bristles' h^2/2 z'' x 4 from divided differences
    "integrator.coarsening": "margin",  # before: a substep doubled after an estimate below 0.02 tolerances
    "integrator.friction_step": "end",  # before: a coil's friction step took N_i at its start and g(v) at its end
    "record.chunk_size_bytes": 786432,  # before: chunks ended by wall time only (recording only: no result moves)
    # before model/engine.py the command was the torque; the rest are the engine's, unused then
    "engine.model": "torque_source",
    "engine.drag_nm": 10.0, "engine.drag_nms_per_rad": 0.02,
    "engine.full_load_speed_rpm": [0.0, 1000.0, 1750.0, 4500.0, 6000.0, 6500.0],
    "engine.full_load_torque_nm": [120.0, 200.0, 320.0, 320.0, 260.0, 200.0],
    "engine.idle_speed_rpm": 800.0, "engine.governor_kp_nms_per_rad": 2.0, "engine.governor_ki_nm_per_rad": 10.0,
    "engine.starter_torque_nm": 60.0, "engine.starter_free_speed_rpm": 300.0, "engine.firing_speed_rpm": 200.0,
    "engine.starter_cutout_rpm": 500.0, "engine.stall_speed_rpm": 300.0,
    "engine_start.key_on_s": 0.1, "engine_start.duration_s": 2.0, "idle.duration_s": 2.0,
    "engine.governor_max_torque_nm": 1.0e9,  # before: the full-load curve alone limited the governor
    # before model/clutch.py there was no clutch (old_stages: no clutch stage)
    "clutch.engagement": [0.0, 0.1, 0.5, 1.0],
    "clutch.clamp_load_n": [0.0, 0.0, 2500.0, 8000.0], "clutch.slip_speed_rad_per_s": [0.0, 100.0],
    "clutch.friction_coefficient": [0.27, 0.30], "clutch.static_peak": 1.0, "clutch.effective_radius_m": 0.1013,
    "clutch.faces": 2, "clutch.lock_tolerance_rad_per_s": 1.0e-3,
    "launch.gear": 1, "launch.start_s": 0.2, "launch.clutch_time_s": 1.5, "launch.pedal": 0.5,
    "launch.pedal_time_s": 0.5, "launch.duration_s": 2.0, "stall.clutch_time_s": 0.1, "stall.duration_s": 1.5,
    "launch.clutch_delay_s": 0.0,  # before: the clutch's ramp began with the pedal's
    "control_plate.enabled": False,  # before: no friction control plate (the rest unused then)
    "control_plate.friction_torque_nm": 15.0, "control_plate.clearance_rad": 0.1396,
    "control_plate.stiffness_nm_per_rad": 5000.0,
    "arc_spring.springs": ["outer"],  # before model/nested_springs.py: one spring, no nested coils
}


def old_stages(tree: dict[str, Any]) -> list[str]:
    """A set from before model/stages.py (inertia.*, shaft.*, tyre.*, clutch.enabled and
    clutch.disc_inertia_kg_m2 instead of driveline.*) turned into the stage list it meant, in
    place: the same bodies with the same values.  The engine stage takes the pump less the disc,
    nudged to the ulp so that engine + disc is the recorded pump bit for bit.  Returns the
    keys so set."""
    if "driveline" in tree or not isinstance(tree.get("inertia"), dict):
        return []
    inertia, shaft, tyre = tree.pop("inertia"), tree.pop("shaft", {}), tree.pop("tyre", {})
    clutch = tree.get("clutch", {}) if isinstance(tree.get("clutch"), dict) else {}
    with_clutch = bool(clutch.pop("enabled", False))
    disc = float(clutch.pop("disc_inertia_kg_m2", 0.005))
    pump = float(inertia["pump_kg_m2"])
    engine = pump - disc if with_clutch else pump
    while with_clutch and engine + disc != pump:
        engine = math.nextafter(engine, math.inf if engine + disc < pump else -math.inf)
    front = ["engine", "clutch", "disc"] if with_clutch else ["engine"]
    stages = {"engine": {"kind": "engine", "inertia_kg_m2": engine}, "clutch": {"kind": "clutch"},
              "disc": {"kind": "inertia", "inertia_kg_m2": disc}, "damper": {"kind": "damper"},
              "hub": {"kind": "inertia", "inertia_kg_m2": inertia["turbine_kg_m2"]},
              "input_shaft": {"kind": "shaft", "stiffness_nm_per_rad": shaft["turbine_stiffness_nm_per_rad"],
                              "damping_nms_per_rad": shaft["turbine_damping_nms_per_rad"]},
              "gearbox": {"kind": "gearbox", "inertia_kg_m2": inertia["gearbox_kg_m2"]},
              "final_drive": {"kind": "differential", "sides": 2},
              "drive_shafts": {"kind": "shaft", "stiffness_nm_per_rad": shaft["drive_stiffness_nm_per_rad"],
                               "damping_nms_per_rad": shaft["drive_damping_nms_per_rad"]},
              "wheels": {"kind": "wheel", "inertia_kg_m2": inertia["wheel_kg_m2"]},
              "tyres": {"kind": "shaft", "stiffness_nm_per_rad": tyre["stiffness_nm_per_rad"],
                        "damping_nms_per_rad": tyre["damping_nms_per_rad"]},
              "vehicle": {"kind": "vehicle"}}
    order = front + ["damper", "hub", "input_shaft", "gearbox", "final_drive", "drive_shafts", "wheels", "tyres",
                     "vehicle"]
    tree["driveline"] = {"stages": order, **{name: stages[name] for name in order}}
    return ["driveline.stages"]


def with_added_keys(document: Any) -> tuple[Any, list[str]]:
    """``document`` (the ``clutch_damper: ros__parameters:`` form) with each of ADDED_KEYS it
    lacks set to its old meaning, and the keys so set."""
    import copy

    if not isinstance(document, Mapping) or not isinstance(document.get(NODE_NAME), Mapping) or \
            not isinstance(document[NODE_NAME].get("ros__parameters"), Mapping):
        return document, []
    out = copy.deepcopy(document)
    added = old_stages(out[NODE_NAME]["ros__parameters"])
    for key, value in ADDED_KEYS.items():
        node = out[NODE_NAME]["ros__parameters"]
        *path, leaf = key.split(".")
        for part in path:
            node = node.setdefault(part, {}) if isinstance(node, dict) else None
            if node is None:
                break
        if isinstance(node, dict) and leaf not in node:
            node[leaf] = value
            added.append(key)
    return out, added
