"""One OpenSim model and its MuJoCo conversion posed alike: what `validate` compares.

OpenSim is the oracle. A pose is a set of OpenSim coordinate values; coupled coordinates follow their
CoordinateCouplerConstraints (OpenSim assembles any other constraint) and MuJoCo gets the same values on the joints
named after the coordinates. A MuJoCo joint tied to another by an `<equality joint>` takes the value
of its polynomial, not OpenSim's: that is what the MuJoCo model does when it runs, so a fitted
coupling's error shows up in the comparison instead of being hidden. A ball or free joint has no
single coordinate; its quaternion is solved from OpenSim's orientation of its body (so that body's
own rotation agrees by construction; its position and its descendants are still compared)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.core.simtk import mat33, vec3
from mbuild.inputs import osim_ranges
from mbuild.inputs.osim_forces import body_named, owned, path_forces

# OpenSim's default assembly accuracy (1e-9) would put that much error into every coordinate the
# assembler solves for (closed loops); the frames are compared to 1e-9 m, so assemble tighter
ASSEMBLY_ACCURACY = 1e-12


@dataclass
class Coordinate:
    name: str
    lower: float
    upper: float
    default: float
    rotational: bool
    locked: bool
    dependent: bool


class Twin:
    """The OpenSim model (with its working state) and the MuJoCo model loaded side by side."""

    def __init__(self, osim_path: Path, mjcf_path: Path):
        import mujoco
        import opensim

        self.osim_path, self.mjcf_path = Path(osim_path), Path(mjcf_path)
        try:
            self.mj = mujoco.MjModel.from_xml_path(str(self.mjcf_path))
        except ValueError as e:
            raise MbuildError(f"MuJoCo cannot load the MJCF: {e}", file=str(self.mjcf_path)) from None
        self.md = mujoco.MjData(self.mj)
        level = opensim.Logger.getLevelString()
        # errors only: the reader has named what of this file is not converted or not found (its
        # meshes), and OpenSim's own warnings on a second load (a mesh file again, renamed duplicate
        # PathWraps: MoBL-ARMS, 77 lines) repeat or do not concern the validation
        opensim.Logger.setLevelString("error")
        try:
            self.os = opensim.Model(str(self.osim_path))
            self.os.set_assembly_accuracy(ASSEMBLY_ACCURACY)
            # a coordinate whose model states no range is validated over its splines' knots, the
            # range the conversion fitted it over (inputs.osim_ranges)
            self.narrowed = osim_ranges.apply(opensim, self.os)
            self.state = self.os.initSystem()
            # the muscles and the PathActuators that are no muscle, by name: the paths validated
            self.paths = path_forces(opensim, self.os)
        except RuntimeError as e:
            raise MbuildError(f"OpenSim cannot read the model: {str(e).strip()[:500]}",
                              file=str(self.osim_path)) from None
        finally:
            opensim.Logger.setLevelString(level)
        self.coords: dict[str, Coordinate] = {}
        cs = self.os.getCoordinateSet()
        for i in range(cs.getSize()):
            c = cs.get(i)
            self.coords[c.getName()] = Coordinate(
                c.getName(), c.getRangeMin(), c.getRangeMax(), c.getDefaultValue(),
                c.getMotionType() == 1, c.getDefaultLocked(), c.isDependent(self.state))
        self._cs = cs
        self.coord_obj = {n: cs.get(n) for n in self.coords}  # looked up once: by name it is slow
        self._couplers()
        self._mj_joints()

    # --- MuJoCo side ------------------------------------------------------------------------------
    def _mj_joints(self) -> None:
        import mujoco

        m = self.mj
        self.jname = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}" for j in range(m.njnt)]
        self.jtype = [int(m.jnt_type[j]) for j in range(m.njnt)]
        self.FREE, self.BALL = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
        self.dependents: dict[int, tuple[int, np.ndarray]] = {}  # joint -> (joint it follows or -1, polycoef)
        for e in range(m.neq):
            if int(m.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT) and m.eq_active0[e]:
                self.dependents[int(m.eq_obj1id[e])] = (int(m.eq_obj2id[e]), np.array(m.eq_data[e, :5]))
        # follow chains of couplings in an order where each joint comes after the one it follows
        order, seen = [], set()

        def visit(j, stack=()):
            if j in seen or j not in self.dependents:
                return
            if j in stack:
                raise MbuildError(f"joint {self.jname[j]} is coupled to itself through <equality joint>",
                                  file=str(self.mjcf_path))
            indep = self.dependents[j][0]
            if indep >= 0:
                visit(indep, stack + (j,))
            seen.add(j)
            order.append(j)

        for j in sorted(self.dependents):
            visit(j)
        self.dep_order = order
        self.coord_joint = {n: self.jname.index(n) for n in self.coords if n in self.jname
                            and self.jtype[self.jname.index(n)] not in (self.FREE, self.BALL)}
        self.unmapped = [self.jname[j] for j in range(m.njnt) if self.jtype[j] not in (self.FREE, self.BALL)
                         and self.jname[j] not in self.coords and j not in self.dependents]

    def body_id(self, name: str) -> int:
        import mujoco

        return mujoco.mj_name2id(self.mj, mujoco.mjtObj.mjOBJ_BODY, name)

    def tendon_id(self, name: str) -> int:
        import mujoco

        return mujoco.mj_name2id(self.mj, mujoco.mjtObj.mjOBJ_TENDON, name)

    # --- OpenSim side -----------------------------------------------------------------------------
    def _couplers(self) -> None:
        """CoordinateCouplerConstraints, evaluated directly (dependent = f(independents)): exact, and
        some 10x cheaper than OpenSim's assembler (60 ms a pose on Rajagopal2016, measured). Any
        other enforced constraint (a closed loop) leaves the pose to `Model.assemble`."""
        import opensim

        self.couplers, self.needs_assembly = [], False
        for con in owned(opensim, self.os, "Constraint"):  # a body's or joint's own ones too
            if not con.get_isEnforced():
                continue
            cc = opensim.CoordinateCouplerConstraint.safeDownCast(con)
            if cc is None:
                self.needs_assembly = True
                continue
            names = cc.getIndependentCoordinateNames()
            self.couplers.append((cc.getDependentCoordinateName(), [names.get(k) for k in range(names.getSize())],
                                  cc.getFunction()))
        # a dependent that drives another coupler is evaluated first
        order, placed = [], set()
        pending = list(self.couplers)
        deps = {d for d, _, _ in pending}
        while pending:
            ready = [c for c in pending if not (set(c[1]) & deps - placed)]
            if not ready:  # a cycle: only the assembler can solve it
                self.needs_assembly = True
                break
            for c in ready:
                order.append(c)
                placed.add(c[0])
                pending.remove(c)
        self.couplers = order

    def pose(self, values: dict[str, float]) -> None:
        """OpenSim at the defaults with `values` set on top, coupled coordinates following their
        constraints, realised to positions."""
        import opensim

        s = self.state
        for c in self.coords.values():
            if not c.dependent:
                self.coord_obj[c.name].setValue(s, values.get(c.name, c.default), False)
        for dep, indeps, fn in self.couplers:
            x = opensim.Vector(len(indeps), 0.0)
            for k, n in enumerate(indeps):
                x.set(k, self.coord_obj[n].getValue(s))
            self.coord_obj[dep].setValue(s, fn.calcValue(x), False)
        if self.needs_assembly:
            self.os.assemble(s)
        self.os.realizePosition(s)

    def values(self) -> dict[str, float]:
        return {n: self.coord_obj[n].getValue(self.state) for n in self.coords}

    def osim_body(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        if name == "ground":
            return np.zeros(3), np.eye(3)
        import opensim

        T = body_named(opensim, self.os, name).getTransformInGround(self.state)
        return vec3(T.p()), mat33(T.R())

    # --- the MuJoCo pose of the OpenSim one -------------------------------------------------------
    def qpos(self, values: dict[str, float] | None = None, solve_balls: bool = True) -> np.ndarray:
        """MuJoCo qpos for OpenSim's current pose (or for `values` of the coordinates, balls left as
        they are in `self.md.qpos`)."""
        import mujoco

        m, d = self.mj, self.md
        vals = self.values() if values is None else values
        q = m.qpos0.copy() if values is None else d.qpos.copy()
        for name, j in self.coord_joint.items():
            q[m.jnt_qposadr[j]] = vals[name]
        for j in self.dep_order:
            indep, c = self.dependents[j]
            x = q[m.jnt_qposadr[indep]] - m.qpos0[m.jnt_qposadr[indep]] if indep >= 0 else 0.0
            q[m.jnt_qposadr[j]] = m.qpos0[m.jnt_qposadr[j]] + sum(c[k] * x ** k for k in range(5))
        if not solve_balls:
            return q
        for j in range(m.njnt):
            if self.jtype[j] not in (self.FREE, self.BALL):
                continue
            b = int(m.jnt_bodyid[j])
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
            if name not in self.osim_bodies():
                continue
            p, R = self.osim_body(name)
            a = m.jnt_qposadr[j]
            if self.jtype[j] == self.FREE:
                q[a:a + 3] = p
                q[a + 3:a + 7] = _quat(R)
            else:
                # the body's rotation with the ball at identity, then the ball that turns it onto OpenSim's
                q[a:a + 4] = [1, 0, 0, 0]
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                R0 = d.xmat[b].reshape(3, 3)
                q[a:a + 4] = _quat(R0.T @ R)
        return q

    def body_name(self, b: int) -> str:
        import mujoco

        return mujoco.mj_id2name(self.mj, mujoco.mjtObj.mjOBJ_BODY, b) or ""

    def osim_bodies(self) -> set[str]:
        if not hasattr(self, "_bodies"):
            import opensim

            # a Body in the model's <components> counts as well as the BodySet's
            self._bodies = {b.getName() for b in owned(opensim, self.os, "Body")}
        return self._bodies

    def mj_pose(self, q: np.ndarray) -> None:
        import mujoco

        self.md.qpos[:] = q
        mujoco.mj_kinematics(self.mj, self.md)
        mujoco.mj_comPos(self.mj, self.md)
        mujoco.mj_tendon(self.mj, self.md)

    def tendon_jacobian(self) -> np.ndarray:
        """d(ten_length)/d(qvel), dense (ntendon x nv); MuJoCo keeps it sparse, rows as the model says."""
        import mujoco

        m = self.mj
        J = np.zeros((m.ntendon, m.nv))
        if m.ntendon and m.nv:
            mujoco.mju_sparse2dense(J, self.md.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        return J

    def velocity(self, q0: np.ndarray, q1: np.ndarray, dt: float) -> np.ndarray:
        """The qvel that takes q0 to q1 in dt (quaternions included)."""
        import mujoco

        v = np.zeros(self.mj.nv)
        mujoco.mj_differentiatePos(self.mj, v, dt, q0, q1)
        return v


def _quat(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle (rad) of the rotation between two frames, accurate near zero (no arccos)."""
    D = Ra.T @ Rb
    w = np.array([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]])
    return float(np.arctan2(np.linalg.norm(w), np.trace(D) - 1.0))
