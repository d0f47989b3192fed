"""What the wrap-fit stage decides and the MJCF writer writes: per wrapped muscle a spatial tendon
through sites and wrapping geoms (sphere or cylinder, optionally with a side site), as plain data.
`Plan()` (empty) means polyline tendons through the waypoint sites only."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Geom:
    name: str
    body: str
    kind: str  # sphere | cylinder
    pos: np.ndarray
    rot: np.ndarray
    radius: float
    half_length: float  # cylinders: for display only (MuJoCo wraps around the infinite cylinder)


@dataclass
class Site:
    name: str
    body: str
    pos: np.ndarray


@dataclass
class Tendon:
    path: list  # ("site", name) or ("geom", name, side site name or None), in path order
    lengthrange: tuple[float, float] | None = None


@dataclass
class Plan:
    geoms: dict[str, Geom] = field(default_factory=dict)
    sites: dict[str, Site] = field(default_factory=dict)
    tendons: dict[str, Tendon] = field(default_factory=dict)
    report: dict = field(default_factory=dict)
