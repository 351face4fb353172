"""Springs nested inside the outer arc spring, each its own chain of coils (doc/dmf.md).

``arc_spring.springs`` lists the springs from the outside in: the first is the outer spring,
whose values are ``arc_spring.*`` themselves; each later one rides inside the one before it and
has its values under ``arc_spring.<name>.*``; the conventional model (``damper.model``) has no
coils and leaves them out.  ``[outer]`` is a single-stage spring,
``[outer, inner]`` a two-stage one, ``[outer, inner, innermost]`` three stages (DMF guides:
LuK, Valeo; Zhang et al. 2025).

A nested spring is shorter than the outer one by its free angle phi and floats in the same
window: a gap of phi / 2 at each end when centred, so that it carries load once the wind-up
has closed phi.  In the consistent formulation (doc/model.md s6) the outer spring's nodes span
(J + 1) beta; a nested spring's J_c + 1 segments span (J + 1) beta - phi, so its element arc
angle is beta_c = ((J + 1) beta - phi) / (J_c + 1), and its segments k_c = (J_c + 1) k_spring,c /
cos^2(beta_c / 2) as the outer spring's (``Parameters.chord_stiffness_n_per_m``): beyond phi the
small-angle rate rises by n_s R^2 k_spring,c.  It lies at the outer spring's radius R (concentric
coils).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

# a nested spring's values, arc_spring.<name>.<key> -> check (parameters._STAGE_SPECS's names)
NESTED_KEYS = {"elements": "count", "free_angle_rad": "pos", "mass_kg": "pos", "rate_n_per_m": "pos",
               "damping_ns_per_m": "nonneg"}
# the outer spring's own keys (parameters.PLANT_SCHEMA): no nested spring may take their names
OUTER_KEYS = ("count", "formulation", "elements", "radius_m", "arc_angle_rad", "mass_kg", "rate_n_per_m",
              "damping_ns_per_m", "springs")
NESTED_MAX = 2  # layout.NESTED_MAX: up to three stages


class NestedSpringError(ValueError):
    """A nested spring that cannot be built; the message names the key."""


@dataclass(frozen=True)
class NestedSpring:
    name: str
    elements: int  # J_c
    free_angle_rad: float  # phi
    mass_kg: float  # per spring
    rate_n_per_m: float  # k_spring,c, straight rate
    damping_ns_per_m: float
    element_arc_angle_rad: float  # beta_c

    @property
    def element_mass_kg(self) -> float:
        """m_c = m_spring,c / J_c."""
        return self.mass_kg / self.elements

    @property
    def chord_stiffness_n_per_m(self) -> float:
        """k_c = (J_c + 1) k_spring,c / cos^2(beta_c / 2) (doc/model.md s6.3)."""
        return (self.elements + 1) * self.rate_n_per_m / math.cos(0.5 * self.element_arc_angle_rad) ** 2

    @property
    def chord_damping_ns_per_m(self) -> float:
        return (self.elements + 1) * self.damping_ns_per_m / math.cos(0.5 * self.element_arc_angle_rad) ** 2


def nested_keys(flat: Mapping[str, Any]) -> dict[str, str]:
    """The keys a (raw) ``arc_spring.springs`` asks for: arc_spring.<name>.<key> -> check, for
    every name after the first."""
    names = flat.get("arc_spring.springs")
    if not isinstance(names, (list, tuple)):
        return {}
    return {f"arc_spring.{name}.{key}": check for name in names[1:] if isinstance(name, str)
            and name not in OUTER_KEYS for key, check in NESTED_KEYS.items()}


def is_nested_key(key: str) -> bool:
    """Whether ``key`` has the form of a nested spring's value, arc_spring.<name>.<key>."""
    parts = key.split(".")
    return len(parts) == 3 and parts[0] == "arc_spring" and parts[1] not in OUTER_KEYS and parts[2] in NESTED_KEYS


def build_nested(values: Mapping[str, Any]) -> tuple[NestedSpring, ...]:
    """The nested springs of ``arc_spring.springs`` (every key already of the right type);
    NestedSpringError naming the key where they cannot be."""
    key = "arc_spring.springs"
    names = list(values[key])
    if len(set(names)) != len(names):
        raise NestedSpringError(f"'{key}' names a spring twice: {names}")
    for name in names[1:]:
        if name in OUTER_KEYS:
            raise NestedSpringError(f"'{key}': '{name}' is a key of the outer spring (arc_spring.{name}); "
                                    f"name the nested spring otherwise")
    if len(names) - 1 > NESTED_MAX:
        raise NestedSpringError(f"'{key}' may nest {NESTED_MAX} springs in the outer one at most (three stages), "
                                f"got {len(names) - 1}")
    if len(names) == 1 or values["damper.model"] == "conventional":  # the lumped model has no coils at all
        return ()
    if values["arc_spring.formulation"] != "consistent":
        raise NestedSpringError(f"'{key}': nested springs need 'arc_spring.formulation: consistent' (their ends "
                                f"are unilateral, doc/model.md s6)")
    J = values["arc_spring.elements"]
    span = (J + 1) * values["arc_spring.arc_angle_rad"] / J  # what the outer spring's nodes span
    out = []
    before, host = 0.0, names[0]
    for name in names[1:]:
        phi = values[f"arc_spring.{name}.free_angle_rad"]
        if phi <= before:
            raise NestedSpringError(f"'arc_spring.{name}.free_angle_rad' ({phi:g} rad) must exceed that of the spring "
                                    f"it rides in, '{host}' ({before:g} rad): a nested spring is shorter than its host, "
                                    f"else it would be longer than the spring around it")
        if phi >= span:
            raise NestedSpringError(f"'arc_spring.{name}.free_angle_rad' ({phi:g} rad) must be less than the outer "
                                    f"spring's span, (J + 1) / J x 'arc_spring.arc_angle_rad' = {span:g} rad")
        if values["end_stop.enabled"] and phi >= values["end_stop.angle_rad"]:
            raise NestedSpringError(f"'arc_spring.{name}.free_angle_rad' ({phi:g} rad) must be less than "
                                    f"'end_stop.angle_rad' ({values['end_stop.angle_rad']:g} rad): it would never engage")
        J_c = values[f"arc_spring.{name}.elements"]
        out.append(NestedSpring(name, J_c, phi, values[f"arc_spring.{name}.mass_kg"],
                                values[f"arc_spring.{name}.rate_n_per_m"], values[f"arc_spring.{name}.damping_ns_per_m"],
                                (span - phi) / (J_c + 1)))
        before, host = phi, name
    return tuple(out)


def nested_rest_displacements(nested: tuple[NestedSpring, ...], radius_m: float, windup_rad: float) -> list[float]:
    """The nested coils' displacements at their frictionless equilibrium for a wind-up: a spring
    the wind-up compresses between the flange edges (beyond its free angle) evenly, as the outer
    spring's; one it does not reach where it is (centred), or pushed as far as the edge that
    reaches it."""
    out: list[float] = []
    for spring in nested:
        gap = 0.5 * radius_m * spring.free_angle_rad
        first, last = radius_m * max(windup_rad, 0.0) - gap, radius_m * min(windup_rad, 0.0) + gap
        J = spring.elements
        if first > last:
            out += [first + (last - first) * (j + 1) / (J + 1) for j in range(J)]
        else:
            out += [min(max(0.0, first), last)] * J
    return out


@dataclass(frozen=True)
class CoilLayout:
    """The state's coils as a view draws them (visual/rerun_view.py): each chain's name and
    count, the outer spring's first, and each coil's rest place along the arc in outer-coil
    pitches (outer coil i at i; a nested coil where it sits inside the outer ones, so that the
    chains overlay as the springs do)."""

    chains: tuple[str, ...]
    counts: tuple[int, ...]
    places: tuple[float, ...]

    @property
    def total(self) -> int:
        return sum(self.counts)

    @property
    def names(self) -> list[str]:
        """Every coil by name, as published (element_damper/joint_states) and drawn: the outer
        spring's element_01 ... element_J, then each nested spring's <name>_01 ... <name>_J_c."""
        return [f"{chain}_{i + 1:02d}" for chain, count in zip(self.chains, self.counts) for i in range(count)]

    @classmethod
    def single(cls, elements: int) -> "CoilLayout":
        return cls(("element",), (elements,), tuple(float(i) for i in range(1, elements + 1)))

    @classmethod
    def of(cls, params) -> "CoilLayout":
        """From a parameter set (model/parameters.Parameters)."""
        J = params.elements
        outer = cls.single(J)
        beta = params.element_arc_angle_rad
        places = list(outer.places)
        for spring in params.nested_springs:
            places += [(0.5 * spring.free_angle_rad + spring.element_arc_angle_rad * (j + 1)) / beta
                       for j in range(spring.elements)]
        nested = params.nested_springs
        return cls(("element",) + tuple(s.name for s in nested), (J,) + tuple(s.elements for s in nested), tuple(places))
