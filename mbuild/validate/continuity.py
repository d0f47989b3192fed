"""What no continuous path can reach: OpenSim's path length jumps where a ConditionalPathPoint
switches in or out away from the straight path, and a MuJoCo tendon's length is continuous in the
joints.

Along a line through a pose (one coordinate over its range [lo, hi], the others held), the integral
of any continuous path's moment-arm error (r = -dL/dq) is the sum J of OpenSim's length jumps on that
line: the smooth parts cancel. By Cauchy-Schwarz the RMS error along the line, the coordinate
uniform, is at least |J| / (hi - lo); over lines through uniformly random poses, at least
sqrt(mean J^2) / (hi - lo). A pair whose bound is above its bar is out of reach of any continuous
path, whatever the conversion fits (Gait2354's psoas: P3 drops at a hip flexion of -90 deg with the
path 19.5 mm shorter, over a 240 deg range)."""

from __future__ import annotations

import numpy as np

from mbuild.core.kinematics import length_jumps

N_LINE = 21  # samples along a line; an interval with a jump (core.kinematics.length_jumps) is bisected
BISECT = 12  # halvings of such an interval: it is then 1/4096 of its width, the smooth part negligible


def line_jumps(at, xs: np.ndarray, L: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Per muscle (the columns of L and r, sampled at the ascending xs of one line), the sum of its
    length jumps along the line: each interval with one (core.kinematics.length_jumps) bisected for
    that muscle alone, `at(x, k)` giving muscle k's (length, moment arm) at x."""
    J = np.zeros(L.shape[1])
    for i, k in zip(*np.nonzero(length_jumps(xs, L, r))):
        J[k] += _jump(lambda x, k=k: at(x, k), xs[i], xs[i + 1], (L[i, k], r[i, k]), (L[i + 1, k], r[i + 1, k]))
    return J


def continuity_bounds(twin, pairs: list[tuple[str, str]], poses: list[dict]) -> dict[tuple[str, str], float]:
    """For each (muscle, coordinate) of `pairs`, muscles whose path is of points with a
    ConditionalPathPoint (the caller's validate.conversion.path_features), the lower bound (m) on any
    continuous path's RMS moment-arm error at uniformly random poses, from the lines through `poses`
    (values of the independent coordinates). OpenSim's moment arm is its computeMomentArm, which is
    -dL/dq off the jumps for a path of points (no wrapping)."""
    by_coord: dict[str, list[str]] = {}
    for muscle, coord in pairs:
        by_coord.setdefault(coord, []).append(muscle)
    out = {}
    for coord, names in sorted(by_coord.items()):
        co = twin.coords[coord]
        lo, hi = co.lower, co.upper
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo) or not poses:
            continue
        muscles = [twin.paths[n] for n in names]
        obj = twin.coord_obj[coord]
        xs = np.linspace(lo, hi, N_LINE)
        J2 = np.zeros(len(names))
        for values in poses:
            def at(x: float, k: int, values=values) -> tuple[float, float]:
                twin.pose({**values, coord: float(x)})
                return muscles[k].getLength(twin.state), muscles[k].computeMomentArm(twin.state, obj)

            L, r = np.empty((N_LINE, len(names))), np.empty((N_LINE, len(names)))
            for i, x in enumerate(xs):
                twin.pose({**values, coord: float(x)})
                L[i] = [m.getLength(twin.state) for m in muscles]
                r[i] = [m.computeMomentArm(twin.state, obj) for m in muscles]
            J2 += line_jumps(at, xs, L, r) ** 2
        for n, bound in zip(names, np.sqrt(J2 / len(poses)) / (hi - lo)):
            out[(n, coord)] = float(bound)
    return out


def _unexplained(a: float, b: float, A, B) -> float:
    """The length change over [a, b] that the moment arms (a trapezoid of -dL/dq) do not account for."""
    return float(B[0] - A[0] + 0.5 * (A[1] + B[1]) * (b - a))


def _jump(at, a: float, b: float, A, B) -> float:
    """A muscle's length jump within [a, b] ((length, moment arm) there: A, B): the interval halved
    BISECT times, each time keeping the half whose length change its moment arms do not explain,
    then that half's unexplained change."""
    for _ in range(BISECT):
        m = 0.5 * (a + b)
        M = at(m)
        if abs(_unexplained(a, m, A, M)) >= abs(_unexplained(m, b, M, B)):
            b, B = m, M
        else:
            a, A = m, M
    return _unexplained(a, b, A, B)
