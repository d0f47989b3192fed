"""The OpenSim adapter: the module, quieted; models loaded at poses; lengths, moment arms and where
a wrapped path runs (for the wrap fit), measured by OpenSim itself."""

from __future__ import annotations

import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from mbuild.core.model import Model, Muscle
from mbuild.core.simtk import vec3


def quiet_opensim():
    """The opensim module, logging errors only and to no file: OpenSim changes directory to a model's
    folder while loading it, so its default opensim.log would land among the build outputs."""
    import opensim  # deferred: loading OpenSim takes seconds, and most commands never need it

    opensim.Logger.setLevelString("error")
    opensim.Logger.removeFileSink()
    return opensim


def _engaged_segments(ref_osim, gp, state, fixed_index):
    """OpenSim's current path as [(wrap object, segment, entry, exit, frame)]: the segment is the index
    of the fixed path point the wrap follows; entry/exit in the wrap object's body frame."""
    osim = ref_osim
    cp = gp.getCurrentPath(state)
    out, last = [], 0
    i = 0
    while i < cp.getSize():
        pp = cp.get(i)
        wp = osim.PathWrapPoint.safeDownCast(pp)
        if wp is None:
            last = fixed_index.get(pp.getName(), last)
            i += 1
            continue
        name = wp.getWrapObject().getName()
        pts = [wp]
        while i + 1 < cp.getSize():
            nxt = osim.PathWrapPoint.safeDownCast(cp.get(i + 1))
            if nxt is None or nxt.getWrapObject().getName() != name:
                break
            pts.append(nxt)
            i += 1
        loc = [vec3(p.getLocation(state)) for p in (pts[0], pts[-1])]
        out.append((name, last, loc[0], loc[1], pts[0].getParentFrame()))
        i += 1
    return out


PARALLEL_CALLS = 1500  # computeMomentArm calls past which the reference is measured on two cores


def _measure_part(path: str, dof_names: list[str], names: list[str], Q, tags, rows) -> dict:
    """`Reference.measure` of the muscles `names` in a process of its own (see there)."""
    ref = Reference(Path(path), SimpleNamespace(dof_names=lambda: dof_names))
    return ref._measure([SimpleNamespace(name=n) for n in names], Q, tags, rows)


class Reference:
    """OpenSim on an .osim whose body frames and names are the IR's: lengths, moment arms and where
    the wrapped path runs, at given poses."""

    def __init__(self, path: Path, model: Model):
        self.path, self.dof_names = Path(path), list(model.dof_names())
        self.osim = quiet_opensim()
        self.m = self.osim.Model(str(path))
        self.s = self.m.initSystem()
        cs = self.m.getCoordinateSet()
        # an IR DoF that is no coordinate here (an axis the model drives by a function of another)
        # follows from the coordinates OpenSim has
        self.coords = [cs.get(n) if cs.contains(n) else None for n in model.dof_names()]
        for c in self.coords:
            if c is not None:
                c.setLocked(self.s, False)

    def pose(self, q) -> None:
        for c, v in zip(self.coords, q):
            if c is not None:
                c.setValue(self.s, float(v), False)
        self.m.realizePosition(self.s)

    def measure(self, muscles: list[Muscle], Q: np.ndarray, tags: np.ndarray, rows: dict[str, np.ndarray]):
        """Per muscle: length and moment arm about each row's swept DoF at its rows, and where the
        wrapped path ran there (`_positions`). OpenSim's computeMomentArm costs milliseconds on a
        model with many constraints (MoBL-ARMS: 8 ms, 2835 calls): past PARALLEL_CALLS, the muscles
        are split in two by their rows and one half measured in a second process, on a second core.
        Each number is OpenSim's at its pose, whichever process takes it."""
        calls = sum(len(rows[m.name]) for m in muscles)
        if calls < PARALLEL_CALLS or (os.cpu_count() or 1) < 2 or len(muscles) < 2:
            return self._measure(muscles, Q, tags, rows)
        import concurrent.futures
        import multiprocessing

        order = sorted(muscles, key=lambda m: -len(rows[m.name]))
        halves, load = ([], []), [0, 0]
        for m in order:  # the heaviest first, each to the lighter half
            k = int(load[1] < load[0])
            halves[k].append(m)
            load[k] += len(rows[m.name])
        names = [m.name for m in halves[1]]
        with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
            there = pool.submit(_measure_part, str(self.path), self.dof_names, names, Q, tags,
                                {n: rows[n] for n in names})
            out = self._measure(halves[0], Q, tags, rows)
            out.update(there.result())
        return {m.name: out[m.name] for m in muscles}

    def _measure(self, muscles, Q, tags, rows):
        out = {m.name: {"L": np.empty(len(rows[m.name])), "MA": np.empty(len(rows[m.name])), "events": []}
               for m in muscles}
        gps = self._paths(muscles)
        fixed = {}
        for m in muscles:
            pps = gps[m.name].getPathPointSet()
            fixed[m.name] = {pps.get(i).getName(): i for i in range(pps.getSize())}
        where = {m.name: {int(r): k for k, r in enumerate(rows[m.name])} for m in muscles}
        for r in range(len(Q)):
            todo = [m for m in muscles if r in where[m.name]]
            if not todo:
                continue
            self.pose(Q[r])
            for m in todo:
                k = where[m.name][r]
                gp = gps[m.name]
                o = out[m.name]
                o["L"][k] = gp.getLength(self.s)
                o["MA"][k] = gp.computeMomentArm(self.s, self.coords[tags[r]])
                ev = _engaged_segments(self.osim, gp, self.s, fixed[m.name])
                o["events"].append(self._positions(ev))
        return out

    def _paths(self, muscles) -> dict:
        """Each muscle's GeometryPath, by the ForceSet (the .osim back end writes every path there), as a
        PathActuator: a muscle is one, and a path actuator is in no getMuscles()."""
        fs = self.m.getForceSet()
        return {m.name: self.osim.PathActuator.safeDownCast(fs.get(m.name)).getGeometryPath() for m in muscles}

    def lengths(self, muscles: list[Muscle], Q: np.ndarray, rows: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Per muscle its path length at its `rows` of poses Q (each pose set once for every muscle
        that needs it): what -dL/dq by central differences is taken from."""
        gps = self._paths(muscles)
        out = {m.name: np.empty(len(rows[m.name])) for m in muscles}
        at: dict[int, list] = {}
        for m in muscles:
            for k, r in enumerate(rows[m.name]):
                at.setdefault(int(r), []).append((m.name, k))
        for r in sorted(at):
            self.pose(Q[r])
            for name, k in at[r]:
                out[name][k] = gps[name].getLength(self.s)
        return out

    def _positions(self, ev):
        """Each engaged wrap's entry/exit (own body frame), and the midpoints between consecutive
        wraps on one segment in either wrap's body frame."""
        rec = []
        for k, (name, seg, a, b, frame) in enumerate(ev):
            item = {"wrap": name, "segment": seg, "order": k, "mid": (a + b) / 2}
            if k > 0 and ev[k - 1][1] == seg:
                pname, _, _, pexit, pframe = ev[k - 1]
                here = self.osim.Vec3(*a)
                v = frame.findStationLocationInAnotherFrame(self.s, here, pframe)
                entry_in_prev = vec3(v)
                v = pframe.findStationLocationInAnotherFrame(self.s, self.osim.Vec3(*pexit), frame)
                exit_in_here = vec3(v)
                item["between"] = (pname, (pexit + entry_in_prev) / 2, (exit_in_here + a) / 2)
            rec.append(item)
        return rec
