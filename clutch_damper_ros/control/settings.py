"""The controller node's parameter set (``config/controller.yaml``), validated once at load."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from ..model.parameters import DEFAULT_CONFIG, ParameterError, Parameters, Spec, load_parameters, read_yaml, \
    validate_overrides, validate_section
from .controllers import LAWS, PROFILES, DemandProfile, DrivelineController, demand_profile

CONTROLLER_NODE_NAME = "driveline_controller"
DEFAULT_CONTROLLER_CONFIG = DEFAULT_CONFIG.with_name("controller.yaml")

CONTROLLER_SCHEMA: dict[str, Spec] = {
    "controller": Spec("str", choices=LAWS),
    "period_ticks": Spec("int", lambda v: v >= 1, "must be >= 1 (the plant's lockstep_period_ticks)"),
    "damping_ratio": Spec("float", lambda v: 0.0 < v <= 5.0, "must be in (0, 5]"),
    "plant_parameters_file": Spec("str"),
    "schedule_file": Spec("str"),
    "demand.source": Spec("str", choices=("profile", "topic")),
    "demand.profile": Spec("str", choices=PROFILES),
    "demand.shift_time_s": Spec("float", lambda v: v > 0.0, "must be > 0"),
    "demand.shift_gear": Spec("int"),
    "command": Spec("str", choices=("combined", "separate")),
}


@dataclass(frozen=True)
class ControllerSettings:
    values: Mapping[str, Any]
    source: str

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def with_overrides(self, overrides: Mapping[str, Any], origin: str = "override") -> "ControllerSettings":
        return ControllerSettings(validate_overrides(self.values, overrides, CONTROLLER_SCHEMA, origin), self.source)

    def plant(self) -> Parameters:
        """The plant's parameter set the gains are derived from (the package's default.yaml unless set)."""
        return load_parameters(self["plant_parameters_file"] or None)

    def profile(self, plant: Parameters) -> DemandProfile:
        try:
            return demand_profile(plant, self["demand.profile"], self["demand.shift_time_s"], self["demand.shift_gear"])
        except ValueError as exc:
            raise ParameterError(f"{self.source}: 'demand.shift_gear': {exc}") from None

    def schedule(self):
        """The gain schedule of the designed controller (``schedule_file``), None for the others."""
        if self["controller"] != "designed":
            return None
        from .design import DesignError, load_schedule

        if not self["schedule_file"]:
            raise ParameterError(f"{self.source}: 'schedule_file': the designed controller needs a gain schedule "
                                 "(clutch-damper design-controller writes DIR/schedule.json)")
        try:
            return load_schedule(self["schedule_file"])
        except DesignError as exc:
            raise ParameterError(f"{self.source}: 'schedule_file': {exc}") from None

    def build(self, plant: Parameters) -> DrivelineController:
        period_s = self["period_ticks"] / plant["publish_rate_hz"]
        try:
            return DrivelineController(plant, self["controller"], period_s, self["damping_ratio"], self.profile(plant),
                                       self.schedule())
        except ValueError as exc:
            if isinstance(exc, ParameterError):
                raise
            raise ParameterError(f"{self.source}: {exc}") from None


def load_controller_settings(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> ControllerSettings:
    path = Path(path) if path is not None else DEFAULT_CONTROLLER_CONFIG
    document = read_yaml(path, "parameter file")
    settings = ControllerSettings(validate_section(document, str(path), CONTROLLER_SCHEMA, CONTROLLER_NODE_NAME), str(path))
    return settings.with_overrides(overrides, "override") if overrides else settings


