"""What the engines themselves do with numbers: the facts behind the per-engine tolerances."""

from __future__ import annotations

import numpy as np

URDF = """<robot name="c">
<link name="a"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
<link name="b"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.1 0.0 0.0"/>
<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def test_pybullet_reads_urdf_in_single_precision(tmp_path):
    """If a pybullet release reads doubles, this fails: then tighten report.TOLERANCE['pybullet']."""
    import pybullet as pb

    path = tmp_path / "c.urdf"
    path.write_text(URDF)
    client = pb.connect(pb.DIRECT)
    try:
        uid = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
        x = pb.getLinkState(uid, 0, computeForwardKinematics=1, physicsClientId=client)[4][0]
    finally:
        pb.disconnect(client)
    assert x == float(np.float32(0.1)) != 0.1


def test_pybullet_refuses_state_queries_past_127_links(tmp_path):
    """Why the cross-simulator check cuts the URDF into sub-trees (crosssim.PYBULLET_MAX_LINKS)."""
    import pybullet as pb

    from mbuild.validate.crosssim import PYBULLET_MAX_LINKS

    def chain(n):
        links = "".join(f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" '
                        f'ixy="0" ixz="0" iyz="0"/></inertial></link>\n' for i in range(n + 1))
        joints = "".join(f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
                         f'<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n'
                         for i in range(1, n + 1))
        return f'<robot name="c">\n{links}{joints}</robot>\n'

    client = pb.connect(pb.DIRECT)
    try:
        ok = []
        for n in (PYBULLET_MAX_LINKS, PYBULLET_MAX_LINKS + 1):
            path = tmp_path / f"c{n}.urdf"
            path.write_text(chain(n))
            uid = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
            try:
                pb.getLinkState(uid, n - 1, physicsClientId=client)
                ok.append(True)
            except pb.error:
                ok.append(False)
    finally:
        pb.disconnect(client)
    assert ok == [True, False]
