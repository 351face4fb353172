"""The driveline as data: named stages from the crank to the road, and the bodies and links the
kernel integrates, derived from them once at load (doc/model.md s4; no ROS import).

The file lists the stages in order (``driveline.stages``) and gives each its kind and values
under its own name (``driveline.<name>.kind``, ``driveline.<name>.inertia_kg_m2`` ...), as
Modelica's ``Rotational`` library connects components flange to flange and openTorsion's
``Assembly`` builds its matrices from a list of elements.  The kinds:

* engine: the crank's inertia; the engine's torque acts here (the first stage);
* inertia: a rigid inertia (flywheel, disc, hub ...);
* clutch: the friction clutch (its characteristic: clutch.*, model/clutch.py), before the damper
  (a clutch-disc damper) or right after its output inertia (a dual-mass flywheel's, on the
  secondary: model/block_clutch.py);
* damper: the arc springs, coil by coil, or the conventional damper (damper.*, arc_spring.*,
  friction.* ...): the kernel's bordered chain;
* shaft: a torsional spring and damper between the bodies on either side;
* gearbox: an inertia referred to the gearbox input; the gear's ratio (gears.*) acts at the
  differential after it;
* differential: the final drive (gears.final_drive_ratio), splitting into ``sides`` identical
  branches (drive shaft, wheel, tyre ...) up to the vehicle;
* wheel: a wheel's inertia, on each side;
* vehicle: the car's mass as an inertia at the wheels, M r^2 (vehicle.*), and the road load
  (road.*): the last stage.

Inertia stages that touch (no shaft between them) are one body.  Before the damper there are
only inertias and at most one clutch: the pump, one body, split by the clutch while it slips
(model/clutch.py).  After the damper each body is one state of the kernel's dense block, the
first of them the damper's output (the turbine, doc/model.md s4), each shaft one link.  A
clutch there separates the first body from the second, with no link between them: the kernel
joins them while it is locked and puts its torque between them while it slips (kernel/driveline.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

# the values each kind takes under driveline.<name>.: key -> (type, "pos" | "nonneg" | "count")
KIND_KEYS: dict[str, dict[str, str]] = {
    "engine": {"inertia_kg_m2": "pos"},
    "inertia": {"inertia_kg_m2": "pos"},
    "clutch": {},
    "damper": {},
    "shaft": {"stiffness_nm_per_rad": "pos", "damping_nms_per_rad": "nonneg"},
    "gearbox": {"inertia_kg_m2": "pos"},
    "differential": {"sides": "count"},
    "wheel": {"inertia_kg_m2": "pos"},
    "vehicle": {},
}
RIGID = ("engine", "inertia", "gearbox", "wheel")  # kinds with an inertia of their own
# a body's role in the kernel's dense block (layout.pack_driveline): which inputs act on it
ROLE_INERTIA, ROLE_GEARBOX, ROLE_WHEEL, ROLE_VEHICLE = 0, 1, 2, 3


INERTIA_NAMES = ("engine", "turbine", "gearbox", "wheel_left", "wheel_right", "vehicle")  # the default driveline's


class StageError(ValueError):
    """A stage list that does not make a driveline; the message starts with the key."""


@dataclass(frozen=True)
class Body:
    """One rigid body: the stages it is made of, its inertia, its role, and its branch after the
    differential (0 before it, and for the vehicle)."""

    name: str
    stages: tuple[str, ...]
    inertia_kg_m2: float
    role: int = ROLE_INERTIA
    side: int = 0


@dataclass(frozen=True)
class Link:
    """A shaft stage between two bodies of the dense block (0: the damper's output).  Geared:
    its upstream end turns at the gearbox's angle / G plus the differential's offset (s4)."""

    name: str
    upstream: int
    downstream: int
    stiffness_nm_per_rad: float
    damping_nms_per_rad: float
    geared: bool = False


@dataclass(frozen=True)
class Driveline:
    """What the stage list makes: the pump (stages before the damper), the clutch among them, and
    the dense block's bodies and links after it."""

    stages: tuple[tuple[str, str], ...]  # (name, kind), in order
    pump_stages: tuple[str, ...]
    pump_inertia_kg_m2: float
    clutch: str | None  # the clutch stage's name, None without one
    disc_inertia_kg_m2: float  # the pump's stages after the clutch (0 without one)
    bodies: tuple[Body, ...]
    links: tuple[Link, ...]

    @property
    def clutch_after_damper(self) -> bool:
        """The clutch joins the block's bodies 0 and 1 (model/block_clutch.py), not the pump's."""
        return self.clutch is not None and self.clutch not in self.pump_stages

    @property
    def engine_side_inertia_kg_m2(self) -> float:
        """J_e: the pump's stages before the clutch."""
        return self.pump_inertia_kg_m2 - self.disc_inertia_kg_m2

    def index(self, role: int) -> tuple[int, ...]:
        """The dense block's bodies of a role (ROLE_*), in order."""
        return tuple(i for i, body in enumerate(self.bodies) if body.role == role)

    @property
    def gearbox(self) -> int:
        return self.index(ROLE_GEARBOX)[0]

    @property
    def wheels(self) -> tuple[int, ...]:
        return self.index(ROLE_WHEEL)

    @property
    def vehicle(self) -> int:
        return self.index(ROLE_VEHICLE)[0]

    def inertia_to_gearbox_kg_m2(self) -> float:
        """The pump and the bodies up to the gearbox: what turns at the engine's speed, locked."""
        return self.pump_inertia_kg_m2 + sum(body.inertia_kg_m2 for body in self.bodies[:self.gearbox + 1])

    def inertia_after_gearbox_kg_m2(self) -> float:
        """The bodies after the differential (wheels, vehicle), at the wheels' speed."""
        return sum(body.inertia_kg_m2 for body in self.bodies[self.gearbox + 1:])

    def shaft_compliance_at_wheels(self, ratio: float) -> float:
        """rad/(N*m) at the wheels of the shafts in series (each stage's sides in parallel), those
        before the gearbox seen through G^2: the rigid-body reduction's (control/driveline.py)."""
        total = 0.0
        for name in dict.fromkeys(link.name for link in self.links):
            links = [link for link in self.links if link.name == name]
            stiffness = sum(link.stiffness_nm_per_rad for link in links)
            before_gearbox = not links[0].geared and links[0].downstream <= self.gearbox
            total += 1.0 / (ratio * ratio * stiffness) if before_gearbox else 1.0 / stiffness
        return total

    def link_named(self, stage: str) -> tuple[int, ...]:
        """The links a shaft stage makes (one per side after the differential)."""
        return tuple(i for i, link in enumerate(self.links) if link.name == stage)


def stage_keys(flat: Mapping[str, Any]) -> dict[str, str]:
    """The keys a (raw, unchecked) stage list asks for, ``driveline.<name>.<key>`` -> check
    ("kind", "pos", "nonneg", "count"): each listed stage's kind, and the values of its kind where
    that is known (an unknown kind is refused at its own key)."""
    keys: dict[str, str] = {}
    stages = flat.get("driveline.stages")
    if not isinstance(stages, (list, tuple)):
        return keys
    for name in stages:
        if not isinstance(name, str):
            continue
        keys[f"driveline.{name}.kind"] = "kind"
        for key, check in KIND_KEYS.get(flat.get(f"driveline.{name}.kind"), {}).items():
            keys[f"driveline.{name}.{key}"] = check
    return keys


def build_driveline(values: Mapping[str, Any]) -> Driveline:
    """The bodies and links of ``driveline.stages`` (every key already of the right type);
    StageError naming the key where the list does not close."""
    names = list(values["driveline.stages"])
    key = "driveline.stages"
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise StageError(f"'{key}' names the stage '{twice}' twice")
    kinds = [values[f"driveline.{n}.kind"] for n in names]
    for n, kind in zip(names, kinds):
        if kind not in KIND_KEYS:
            raise StageError(f"'driveline.{n}.kind' must be one of {', '.join(KIND_KEYS)}, got {kind!r}")
    if not names or kinds[0] != "engine":
        raise StageError(f"'{key}' must start with the engine (a stage of kind engine), got {names[:1]}")
    if kinds.count("damper") != 1:
        raise StageError(f"'{key}' must hold exactly one stage of kind damper, got {kinds.count('damper')}")
    for kind in ("engine", "gearbox", "differential", "vehicle"):
        if kinds.count(kind) != 1:
            raise StageError(f"'{key}' must hold exactly one stage of kind {kind}, got {kinds.count(kind)}")
    if kinds[-1] != "vehicle":
        raise StageError(f"'{key}' must end with the vehicle, got '{names[-1]}' ({kinds[-1]})")
    damper = kinds.index("damper")

    # the pump: inertias and at most one clutch, rigid
    pump_inertia = 0.0
    disc = 0.0
    clutch = None
    for n, kind in zip(names[:damper], kinds[:damper]):
        if kind == "clutch":
            if clutch is not None or n == names[damper - 1]:
                raise StageError(f"'{key}': the clutch '{n}' must have an inertia on each side, before the damper")
            clutch = n
        elif kind in ("engine", "inertia"):
            inertia = values[f"driveline.{n}.inertia_kg_m2"]
            pump_inertia += inertia
            if clutch is not None:
                disc += inertia
        else:
            raise StageError(f"'{key}': '{n}' ({kind}) before the damper: there only inertias and a clutch "
                             f"(the pump is one body)")

    # the dense block: bodies where inertias touch, a link per shaft (per side after the differential)
    bodies: list[Body] = []
    links: list[Link] = []
    rest = list(zip(names[damper + 1:], kinds[damper + 1:]))
    if not rest or rest[0][1] not in RIGID:
        raise StageError(f"'{key}': the damper '{names[damper]}' must be followed by an inertia (its output side)")
    sides = 1
    after_differential = False
    geared = False  # the next shaft starts at the differential
    pending: list[tuple[str, float, int]] = []  # the next body's stages: (name, inertia, role)
    shaft: tuple[str, float, float, bool] | None = None  # the link waiting for its downstream body
    ends: list[int] = []  # the bodies the next link starts from, one per side
    after_clutch = False  # the clutch after the damper closed the first body; the next joins it

    def close() -> None:
        nonlocal pending, shaft, ends
        role = max(r for _, _, r in pending)
        here = tuple(s for s, _, _ in pending)
        inertia = 0.0
        for _, j, _ in pending:
            inertia += j
        count = 1 if role == ROLE_VEHICLE else sides
        made = []
        for side in range(count):
            made.append(len(bodies))
            label = "+".join(here) + (f"[{side}]" if count > 1 else "")
            bodies.append(Body(label, here, inertia, role, side))
        if shaft is not None:
            name, k, c, is_geared = shaft
            pairs = zip(ends, made) if len(ends) == len(made) else [(u, d) for u in ends for d in made]
            for upstream, downstream in pairs:
                links.append(Link(name, upstream, downstream, k, c, is_geared))
        ends, pending, shaft = made, [], None

    for n, kind in rest:
        if after_clutch and kind not in ("engine", "inertia"):
            raise StageError(f"'{key}': the clutch '{clutch}' must be followed by an inertia (its disc), got "
                             f"'{n}' ({kind})")
        if kind == "clutch":
            if clutch is not None:
                raise StageError(f"'{key}': a second clutch '{n}': the driveline has one (at '{clutch}')")
            if bodies or shaft is not None or not pending:
                raise StageError(f"'{key}': the clutch '{n}' after the damper must follow the damper's output "
                                 f"inertia directly (a dual-mass flywheel's secondary), with no shaft before it")
            clutch = n
            close()
            after_clutch = True
            continue
        after_clutch = False
        if kind in RIGID:
            if kind == "wheel" and not after_differential:
                raise StageError(f"'{key}': the wheel '{n}' must come after the differential")
            if geared:
                raise StageError(f"'{key}': the differential must be followed by a shaft (the drive shafts), "
                                 f"got '{n}'")
            pending.append((n, values[f"driveline.{n}.inertia_kg_m2"],
                            {"gearbox": ROLE_GEARBOX, "wheel": ROLE_WHEEL}.get(kind, ROLE_INERTIA)))
        elif kind == "shaft":
            if shaft is not None and not pending:
                raise StageError(f"'{key}': the shafts '{shaft[0]}' and '{n}' meet with no inertia between them")
            if pending:
                close()
            shaft = (n, values[f"driveline.{n}.stiffness_nm_per_rad"], values[f"driveline.{n}.damping_nms_per_rad"],
                     geared)
            geared = False
        elif kind == "differential":
            if not pending or pending[-1][2] != ROLE_GEARBOX:
                raise StageError(f"'{key}': the differential '{n}' must follow the gearbox directly")
            close()
            sides = int(values[f"driveline.{n}.sides"])
            after_differential = geared = True
        elif kind == "vehicle":
            if pending:
                close()
            if shaft is None:
                raise StageError(f"'{key}': the vehicle must follow a shaft (the tyres)")
            mass, radius = values["vehicle.mass_kg"], values["vehicle.tyre_radius_m"]
            pending = [(n, mass * radius ** 2, ROLE_VEHICLE)]  # as Parameters.vehicle_inertia_kg_m2
            close()
        else:
            raise StageError(f"'{key}': '{n}' ({kind}) after the damper: there only inertias, a clutch, shafts, "
                             f"the gearbox, the differential, wheels and the vehicle")
    if not after_differential or not any(b.role == ROLE_WHEEL for b in bodies):
        raise StageError(f"'{key}': wheels (a stage of kind wheel) must follow the differential")
    if clutch is not None and clutch not in names[:damper] and bodies[1].role != ROLE_INERTIA:
        raise StageError(f"'{key}': the disc after the clutch '{clutch}' must be an inertia of its own, with a "
                         f"shaft to the gearbox, got '{bodies[1].name}'")
    return Driveline(tuple(zip(names, kinds)), tuple(names[:damper]), pump_inertia, clutch, disc, tuple(bodies),
                     tuple(links))


def body_names(driveline: Driveline) -> tuple[str, ...]:
    """The names of the bodies a Result's angles and speeds have (the pump, then the dense
    block's): engine, turbine (the damper's output), gearbox, wheel_left / wheel_right (or
    wheel_<side>), vehicle, and any other body by its stages; INERTIA_NAMES for the default."""
    names = ["engine"]
    wheels = sum(1 for body in driveline.bodies if body.role == ROLE_WHEEL)
    for i, body in enumerate(driveline.bodies):
        if i == 0:
            names.append("turbine")
        elif body.role == ROLE_GEARBOX:
            names.append("gearbox")
        elif body.role == ROLE_WHEEL:
            names.append(("wheel_left", "wheel_right")[body.side] if wheels == 2 else f"wheel_{body.side}")
        elif body.role == ROLE_VEHICLE:
            names.append("vehicle")
        else:
            names.append(body.name)
    return tuple(names)


def published_bodies(driveline: Driveline) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """The bodies as the node, the bag, the FMU and the views publish them, and their columns in a
    Result's angles and speeds (body_names order): the engine, the damper's output, the gearbox,
    the wheels and the vehicle first, the default's six in its order (INERTIA_NAMES), so that a
    consumer that reads the first six by place reads the same bodies on every stage list; then
    any other body (a dual-mass flywheel's disc) in the list's order."""
    names = body_names(driveline)
    first = [0, 1, 1 + driveline.gearbox] + [1 + w for w in driveline.wheels] + [1 + driveline.vehicle]
    order = tuple(first + [c for c in range(len(names)) if c not in first])
    return tuple(names[c] for c in order), order
