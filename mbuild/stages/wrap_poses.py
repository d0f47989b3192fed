"""The poses the wrap fit (`stages.wrapfit`) measures its candidates at: sweeps of each DoF the wrapped
muscles span, random combined poses of all of them, and dense lines between random combined poses
along which a MuJoCo candidate's length must not step where OpenSim's does not (`Jumps`)."""

from __future__ import annotations

import numpy as np

from mbuild.core.model import Model, Muscle
from mbuild.engines.opensim import Reference

# beside the sweeps, random poses of every DoF the wrapped muscles span at once, against OpenSim's
# -dL/dq by central differences (as the conversion's validation checks them): a side site or radius
# chosen on sweeps alone can put the path on the wrong side once two joints move together (arm26's
# TRIlong about the shoulder: 34 bars off at combined poses, within the bar on its sweep)
N_COMBINED = 24
COMBINED_SEED = 5  # not the validation's (1): the fit is checked at poses it has not seen
COMBINED_WEIGHT = 1.0  # a pair's combined rows weigh as much as its sweep
STEP_FRACTION, STEP_MAX = 1e-5, 1e-3  # the central difference step, of the DoF's range (the validation's)
# MuJoCo's wrapping can take the long way round a geom over a narrow band of poses, where the side
# site's side of the wrapping plane flips (arm26's TRIlong: 9 cm longer for 0.04 rad of shoulder
# elevation at any elbow angle, found by the validation's random poses, missed by every sweep). Each
# candidate's length is checked along lines between random combined poses, densely enough to see
# such a band, and a candidate whose length steps there, where OpenSim's does not, is not chosen
N_LINES, N_ALONG, LINES_SEED = 8, 160, 9
JUMP_TOL = 5e-3  # m: a step in l_mt between neighbouring points along a line (its second difference; a
# kink, the moment arm changing at once where a wrap engages, shows as that change times the spacing,
# under 2 mm at this density)


def sweeps(model: Model, muscles: list[Muscle], n: int):
    """Sweeps of every unlocked DoF some wrapped muscle spans: poses Q, the swept DoF per row, and
    each muscle's rows."""
    names = model.dof_names()
    spans, dofs, cols, lo, hi = box(model, muscles)
    Q = np.zeros((n * len(dofs), len(names)))
    tags = np.zeros(n * len(dofs), int)
    for k in range(len(dofs)):
        Q[k * n:(k + 1) * n, cols[k]] = np.linspace(lo[k], hi[k], n)
        tags[k * n:(k + 1) * n] = cols[k]
    rows = {m.name: np.flatnonzero(np.isin(tags, [names.index(d) for d in spans[m.name]])) for m in muscles}
    if getattr(model, "couplings", None):
        Q = model.apply_couplings(Q)  # driven DoFs where their drivers put them, in both engines
    return Q, tags, rows


def box(model: Model, muscles: list[Muscle]):
    """The unlocked DoFs the wrapped `muscles` span (drivers only), in the model's order: each
    muscle's, all of them, their columns in a pose and their ranges."""
    names = model.dof_names()
    locked = {d.name for d in model.dofs() if d.locked}
    spans = {m.name: [d for d in model.spanned_dofs([w.body for w in m.waypoints]) if d not in locked]
             for m in muscles}
    dofs = [d for d in names if any(d in s for s in spans.values())]
    by_name = {d.name: d for d in model.dofs()}
    cols = np.array([names.index(d) for d in dofs], int)
    return spans, dofs, cols, np.array([by_name[d].lower for d in dofs]), np.array([by_name[d].upper for d in dofs])


def combined(model: Model, muscles: list[Muscle], n: int, seed: int):
    """`n` random poses of every unlocked DoF some wrapped muscle spans at once (drivers only: driven
    DoFs follow), each pose once per such DoF: poses Q, the DoF of each row, each muscle's rows, and
    per row the poses a central difference along that DoF takes (clipped to its range) and their
    distance apart; last, each row's pose once (the rows of one pose differ only in their DoF)."""
    names = model.dof_names()
    spans, dofs, cols, lo, hi = box(model, muscles)
    P = np.zeros((n, len(names)))
    P[:, cols] = lo + (hi - lo) * np.random.default_rng(seed).random((n, len(dofs)))
    Q = np.repeat(P, len(dofs), axis=0)
    which = np.tile(np.arange(len(dofs)), n)
    tags = cols[which]
    rows = np.arange(len(Q))
    h = np.minimum(STEP_FRACTION * (hi - lo), STEP_MAX)[which]
    down, up = Q.copy(), Q.copy()
    down[rows, tags] = np.maximum(Q[rows, tags] - h, lo[which])
    up[rows, tags] = np.minimum(Q[rows, tags] + h, hi[which])
    apart = up[rows, tags] - down[rows, tags]
    mrows = {m.name: np.flatnonzero(np.isin(tags, [names.index(d) for d in spans[m.name]])) for m in muscles}
    if getattr(model, "couplings", None):
        Q, down, up = (model.apply_couplings(x) for x in (Q, down, up))
    return Q, tags, mrows, down, up, apart, rows // len(dofs)


def lines(model: Model, muscles: list[Muscle], k: int, n: int, seed: int) -> np.ndarray:
    """Poses at `n` points along each of `k` lines between random combined poses of every unlocked DoF
    some wrapped muscle spans (driven DoFs follow their drivers): (k * n, D), line by line."""
    names = model.dof_names()
    _, dofs, cols, lo, hi = box(model, muscles)
    ends = lo + (hi - lo) * np.random.default_rng(seed).random((k, 2, len(dofs)))
    t = np.linspace(0.0, 1.0, n)[None, :, None]
    Q = np.zeros((k * n, len(names)))
    Q[:, cols] = (ends[:, :1] + t * (ends[:, 1:] - ends[:, :1])).reshape(k * n, len(dofs))
    return model.apply_couplings(Q) if getattr(model, "couplings", None) else Q


def steps(L: np.ndarray, n: int) -> np.ndarray:
    """|second difference| of lengths L (k * n, T) along each line: (k, n - 2, T); a smooth path's is
    its curvature times the spacing squared, a step's the step itself."""
    L = L.reshape(-1, n, L.shape[-1])
    return np.abs(L[:, 2:] - 2 * L[:, 1:-1] + L[:, :-2])


class Jumps:
    """Where a MuJoCo candidate's length steps along the lines (`lines`) and OpenSim's does not."""

    def __init__(self, lines: np.ndarray, opensim: Reference, muscles: dict[str, Muscle]):
        self.Q, self.opensim, self.muscles = lines, opensim, muscles
        self.cache: dict[tuple, float] = {}

    def opensim_step(self, mname: str, r: int) -> float:
        """OpenSim's |second difference| at line rows r - 1, r, r + 1."""
        key = (mname, r)
        if key not in self.cache:
            rows = {mname: np.array([r - 1, r, r + 1])}
            L = self.opensim.lengths([self.muscles[mname]], self.Q, rows)[mname]
            self.cache[key] = float(abs(L[2] - 2 * L[1] + L[0]))
        return self.cache[key]

    def worst(self, trial, keyed: dict[str, list[str]]) -> dict[str, list[float]]:
        """Per muscle, per candidate tendon: its largest step of MuJoCo's own (0 where none)."""
        rows = np.arange(len(self.Q))
        got = trial.run_many(self.Q, None, {mname: (rows, tnames, None) for mname, tnames in keyed.items()})
        out = {}
        for mname, (L, _) in got.items():
            found = steps(L, N_ALONG)
            res = []
            for k in range(L.shape[1]):
                st = found[:, :, k]
                worst = 0.0
                for line, i in zip(*np.nonzero(st > JUMP_TOL)):
                    r = int(line * N_ALONG + i + 1)
                    if self.opensim_step(mname, r) < 0.5 * st[line, i]:
                        worst = max(worst, float(st[line, i]))
                res.append(worst)
            out[mname] = res
        return out
