"""Number formatting and XML output shared by the back ends: shortest round-trip floats (so that
engines read back the exact doubles) and byte-stable serialisation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from mbuild.core.files import write_bytes


def num(x: float) -> str:
    return repr(float(x) + 0.0)  # + 0.0 turns -0.0 into 0.0


def vec(v) -> str:
    return " ".join(num(x) for x in np.asarray(v, float).ravel())


def sub(parent, tag: str, text: str | None = None, **attrs) -> etree._Element:
    el = etree.SubElement(parent, tag, {k: str(v) for k, v in attrs.items()})
    if text is not None:
        el.text = text
    return el


# OpenSim names some nested classes Class::Member (HuntCrossleyForce::ContactParametersSet), which is
# not an XML name lxml will make: such an element is made as Class__SCOPE__Member and renamed here
SCOPE = "__SCOPE__"


def write(root: etree._Element, path: Path, comment: str | None = None) -> None:
    if comment:
        root.addprevious(etree.Comment(f" {comment} "))
    data = etree.tostring(root.getroottree(), pretty_print=True, xml_declaration=True, encoding="UTF-8")
    write_bytes(path, data.replace(SCOPE.encode(), b"::"))


def interim_name(body: str, k: int) -> str:
    """Name of the massless link after the k-th DoF of a multi-DoF joint, as in the paper's SDF."""
    return f"{body}_interim_{k}"


# Links that exist only to split a joint carry negligible but valid inertia (engines reject zero).
INTERIM_MASS = 1e-8  # kg
INTERIM_INERTIA = 1e-14  # kg m^2
