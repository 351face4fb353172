"""What the FMU's binary (native/fmi_python.c) calls to make the slave: the pythonfmu (FMI 2.0)
or pythonfmu3 (FMI 3.0) slave class named by the FMU's resources, instantiated as their own
wrappers would.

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


def slave_class(module, fmi_version: int = 2):
    """The module's own subclass of pythonfmu's Fmi2Slave (pythonfmu3's Fmi3Slave), the most
    derived if several."""
    if fmi_version == 3:
        from pythonfmu3 import Fmi3Slave as base
    else:
        from pythonfmu import Fmi2Slave as base

    found = [c for c in vars(module).values()
             if isinstance(c, type) and issubclass(c, base) and c is not base and c.__module__ == module.__name__]
    if not found:
        raise TypeError(f"{module.__name__}: no subclass of {base.__module__.split('.')[0]}.{base.__name__}")
    return max(found, key=lambda c: len(c.__mro__))


def check_token(folder: Path, token: str, fmi_version: int) -> None:
    """The GUID (FMI 2.0) or instantiation token (FMI 3.0) the host passed must be this FMU's,
    as its modelDescription.xml beside the resources gives it (a host that passes another
    FMU's description would set the wrong variables)."""
    import xml.etree.ElementTree as ET

    description = folder.parent / "modelDescription.xml"
    if not description.is_file():
        return  # a host that unpacked the resources alone: nothing to hold the token against
    attribute = "instantiationToken" if fmi_version == 3 else "guid"
    expected = ET.parse(description).getroot().get(attribute)
    if expected is not None and token != expected:
        what = "instantiation token" if fmi_version == 3 else "GUID"
        raise ValueError(f"the {what} {token!r} is not this FMU's ({expected!r} in {description})")


def instantiate(resources: str, instance_name: str, visible: int, fmi_version: int = 2, token: str | None = None):
    """The slave object of fmi2Instantiate / fmi3InstantiateCoSimulation (and of a reset)."""
    folder = Path(resources)
    if not (folder / "slavemodule.txt").is_file():
        raise FileNotFoundError(f"the resource location {resources!r} holds no slavemodule.txt: not this FMU's "
                                f"resources folder")
    if token is not None:
        check_token(folder, token, fmi_version)
    if str(folder) not in sys.path:  # as pythonfmu does: the slave may import files beside it
        sys.path.insert(0, str(folder))
    cls = slave_class(_module(folder), fmi_version)
    return cls(instance_name=instance_name, resources=str(folder), visible=bool(visible))
