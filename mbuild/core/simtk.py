"""SimTK values (OpenSim's Vec3, Mat33, Rotation) as numpy arrays: one definition for the reader, the
engine adapter and the checks. Duck-typed (`.get`), so this floor does not load OpenSim."""

from __future__ import annotations

import numpy as np


def vec3(v) -> np.ndarray:
    """A SimTK Vec3 as a float array (3,)."""
    return np.array([v.get(i) for i in range(3)], float)


def mat33(M) -> np.ndarray:
    """A SimTK Mat33 (or anything with .get(i, j)) as a float array (3, 3)."""
    return np.array([[M.get(i, j) for j in range(3)] for i in range(3)], float)


def rotation(R) -> np.ndarray:
    """A SimTK Rotation as a float array (3, 3)."""
    return mat33(R.asMat33())
