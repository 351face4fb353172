"""ROS parameter descriptors from the project's schema and parameter file: one per key, with its
type, what the file's comment says of it (unit and source), the range the schema enforces and
``read_only`` where a change needs a restart."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ..model.parameters import Spec, parameter_comments

ROS_TYPES = {"float": ParameterType.PARAMETER_DOUBLE, "int": ParameterType.PARAMETER_INTEGER,
             "bool": ParameterType.PARAMETER_BOOL, "str": ParameterType.PARAMETER_STRING,
             "floats": ParameterType.PARAMETER_DOUBLE_ARRAY, "strs": ParameterType.PARAMETER_STRING_ARRAY}
_INT_MAX = 2 ** 63 - 1


def _finite(x: float) -> float:
    return math.copysign(sys.float_info.max, x) if math.isinf(x) else x


def descriptor(key: str, spec: Spec, comment: str, read_only: bool) -> ParameterDescriptor:
    """A new descriptor for ``key`` (rclpy stores and renames the object it is given: one shared
    object would carry the last key's name for every key)."""
    constraints = spec.requirement or (f"one of: {', '.join(spec.choices)}" if spec.choices else "")
    d = ParameterDescriptor(name=key, type=ROS_TYPES[spec.kind], description=comment,
                            additional_constraints=constraints, read_only=read_only,
                            dynamic_typing=True)  # an integer for a real-valued key is taken (1 for 1.0)
    bounds = spec.bounds()
    if bounds is not None and spec.kind == "int":
        low = -_INT_MAX if math.isinf(bounds[0]) else int(bounds[0])
        high = _INT_MAX if math.isinf(bounds[1]) else int(bounds[1])
        d.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
    elif bounds is not None:
        d.floating_point_range = [FloatingPointRange(from_value=_finite(bounds[0]), to_value=_finite(bounds[1]),
                                                     step=0.0)]
    return d


def descriptors(schema: Mapping[str, Spec], config: str | Path | None = None,
                read_only: set[str] | frozenset[str] = frozenset()) -> dict[str, ParameterDescriptor]:
    """One descriptor per key of ``schema``, described from ``config``'s comments."""
    comments = parameter_comments(config)
    return {key: descriptor(key, spec, comments.get(key, ""), key in read_only) for key, spec in schema.items()}
