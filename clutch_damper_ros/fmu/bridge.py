"""What the FMU's binary (native/fmi2_python.c) calls to make the slave: the pythonfmu slave
class named by the FMU's resources, instantiated as pythonfmu's own wrapper would.

Kept in Python so that the C side holds one reference per instance and nothing else.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

def _module(resources: Path):
    """The slave module of this FMU's resources (slavemodule.txt names it), loaded from that
    folder for each instance: two FMUs, or two extractions of one, never share it, and it goes
    with its last instance (a host that loads the FMU again and again keeps no old copies)."""
    name = (resources / "slavemodule.txt").read_text(encoding="utf-8").strip()
    spec = importlib.util.spec_from_file_location(name, resources / f"{name}.py")
    if spec is None or spec.loader is None:
        raise ImportError(f"{resources}: no slave module {name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def slave_class(module):
    """The module's own subclass of pythonfmu's Fmi2Slave, the most derived if several."""
    from pythonfmu import Fmi2Slave

    found = [c for c in vars(module).values()
             if isinstance(c, type) and issubclass(c, Fmi2Slave) and c is not Fmi2Slave
             and c.__module__ == module.__name__]
    if not found:
        raise TypeError(f"{module.__name__}: no subclass of pythonfmu.Fmi2Slave")
    return max(found, key=lambda c: len(c.__mro__))


def instantiate(resources: str, instance_name: str, visible: int):
    """fmi2Instantiate's slave object (and fmi2Reset's new one)."""
    folder = Path(resources)
    if str(folder) not in sys.path:  # as pythonfmu does: the slave may import files beside it
        sys.path.insert(0, str(folder))
    cls = slave_class(_module(folder))
    return cls(instance_name=instance_name, resources=str(folder), visible=bool(visible))
