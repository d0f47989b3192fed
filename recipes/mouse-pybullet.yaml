# The whole mouse for stock pybullet 3.2.7, which answers no state query (getLinkState,
# getBasePositionAndOrientation, getJointState) on a multibody of 128 links or more. Measured on
# synthetic chains: the limit counts the multibody's links besides the base (getNumJoints), fixed-joint
# links included; a floating base is not counted (127 revolute links on a free base answer, 128 do
# not). mouse.yaml's URDF has 225 (a link per DoF through interim links, + 2 fixed wrist frames).
# Here DoFs are welded at the rest pose (`reduce`) and welded bodies merged into their parent's link
# (`simulation.pybullet.merge_fixed`), so the URDF has one link per kept DoF: 35, a margin of 92.
schema: mbuild-recipe/1
extends: mouse.yaml
name: mouse-pybullet
description: >-
  The whole-body mouse reduced for pybullet 3.2.7 (< 128 links): the limb DoFs (but the redundant ankle
  inversion) but the digits, four spine flexions and the head kept; the rest welded at the rest pose.
validate:
  # the paper's counts (225 joints) do not apply to a reduced model
  paper: false
reduce:
  weld:
    # Spine: weld lateral bending and axial rotation (±5° each) of every vertebra (they lead each
    # joint's DoF order bending, rotation, flexion, so they fold into the joint frame), the whole
    # thoracic spine (the rib cage is stiff) and all but four flexions. Measured: with the 27 flexions
    # kept, pybullet's hard limits (its iterative constraint solver over a 27-joint chain carrying the
    # body weight) leaked 30-45° beyond the ±5-9° ranges after the drop; the limit springs
    # (K = 0.01 N m/rad, ~1 rad of sag under the mouse's own weight on a 3 cm lever) cannot hold it.
    # Kept: the lumbosacral and mid-lumbar flexions, the neck's base and middle flexions.
    - Cervical*_bending
    - Cervical*_rotation
    - Thoracic*
    - Lumbar*_bending
    - Lumbar*_rotation
    - Lumbar[12]_flexion
    - Lumbar[45]_flexion
    - Cervical[1235-7]_flexion
    # Tail: no muscles act on it; its 23 light vertebrae leaked 30° through their hard limits on
    # the floor. Welded whole at the rest curve (merged into the pelvis link).
    - Tail*
    # Ankle inversion rotates about the same axis as ankle adduction (the released model's
    # duplicate, README): kinematically one DoF, and pybullet's solver let the redundant pair drift
    # 32° beyond their separate ranges. Inversion leads the joint's DoFs, so it folds into the joint
    # frame at its rest value (-1.5°); adduction's [-30, 30]° keeps the joint's motion about that axis.
    - LAnkle_inversion
    - RAnkle_inversion
    # Digits: every metacarpal, metatarsal and phalanx flexion (40 DoFs, ranges +-5 deg, principal
    # moments 2e-14 .. 2e-12 kg m^2), welded at rest and merged into the wrist's / the tarsus' link.
    # Measured on the 2 s drop with the 120 muscles: with them kept, the digit muscles (EDL, FDL,
    # PL, PB, PDQA, PDQI, EHL) on links of 1e-9 kg m^2 drove RAnkle_flexion 131 deg beyond its range;
    # welded, those muscles pull on the tarsus link (the sidecar puts their waypoints in its frame)
    # and act on the ankle, the model has 35 links.
    - ?MetaCarpus*
    - ?FPhalange*
    - ?Metatarsus*
    - ?BPhalange*
    # Kept (35): 4 spine flexions (Lumbar3, Lumbar6, Cervical4, Cervical8), the head (3), per side the
    # scapula rotation, shoulder (3), elbow flexion and supination, wrist adduction and flexion, hip
    # (3), knee flexion, ankle adduction and flexion: the joints the 120 muscles span.
simulation:
  # default muscle activation/excitation of `mbuild simulate` (a resting tone)
  activation: 0.01
  pybullet:
    # Collisions: every link's bone meshes (pybullet uses their convex hulls) collide with the plane,
    # none with another link of the mouse: pybullet skips self-collision unless a URDF is loaded with
    # URDF_USE_SELF_COLLISION, which mbuild.simulate does not set, for the reason given in mouse.yaml's
    # simulation.mujoco.bone_contacts (digitised bones interpenetrate at rest).
    # welded bodies join their parent's link: the URDF has 35 links instead of 225
    merge_fixed: true
    # 8 kHz, with one internal step (numSubSteps below): the muscle forces are computed at every step
    # pybullet takes. At 1 kHz with 8 internal steps they were held over 1 ms, explicit on links whose
    # muscle stiffness gives omega dt > 2 at 1 ms: under random excitation (0.3, 50 ms, 0.5 s) the
    # final mean link speed was 0.09-7.5 m/s over excitation seeds 0-4, kinetic energy up to 0.95 J
    # (MuJoCo on the same seeds: 0.016-0.046 m/s, ~1e-5 J); at 0.125 ms, 0.008-0.043 m/s, <= 4e-5 J.
    # The contacts and hard limits see the same 0.125 ms internal step as before.
    timestep: 0.000125
    # no URDF joint damping (`joint_damping`): pybullet applies it explicitly, and even 1e-6 N m s/rad
    # made the spine of a free-falling mouse ring at +-100 rad/s (alternating signs) within 50 ms at
    # 1 kHz: inside a free body a spine joint's effective inertia is far below its vertebra's
    # the digits' principal moments are 2e-14 .. 2e-12 kg m^2 (sqrt(K/I) up to 7e5 rad/s); pybullet's
    # explicit external forces (muscles, springs) on them need steps < 1 us. Every URDF link's
    # principal moments are floored at 1e-9 kg m^2 (an armature-like 'minimum inertia'): at most 35
    # links x 1e-9 add < 0.2 % to the whole body's ~3e-5 kg m^2; masses and centres of mass are unchanged.
    min_inertia: 1.0e-9
    # LimitSprings (K = 0.01, B = 1e-4) act only on DoFs where max(sqrt(K / I_eff) dt, B dt / I_eff)
    # <= this. Measured on the 2 s drop: with 0.5 (14 heavy DoFs sprung) the model blew up (13 m/s);
    # with no springs (pybullet's hard <limit>s everywhere) it settled. 1e-3 leaves no DoF sprung.
    spring_max_omega_dt: 1.0e-3
    # the model starts at rest with its lowest point this far above the plane
    drop_height: 0.02
    # pybullet.setPhysicsEngineParameter keywords. numSubSteps: 1, each 0.125 ms stepSimulation one
    # internal step (measured: an applied force acts on all internal steps, so 8 internal steps per
    # 1 ms held the muscles' forces for 1 ms; see timestep). The hard <limit>s need the 0.125 ms
    # internal step: at 1 ms, on the 2 s drop with muscles at 0.01 the worst excess beyond a range after 50 ms was
    # 17.4 deg (RShoulder_rotation, a steady creep) with 1 step, 25.6 with 2, 1.05 with 4, 0.47 with 8
    # (Cervical4_flexion); under random excitation (0.3, 50 ms, 0.5 s) 9.9 deg with 4, 0.84 with 8.
    # numSolverIterations stays pybullet's 50: 200 iterations at 1 step still leaked 16 deg, 20
    # iterations at 8 steps 9.6 deg; solverResidualThreshold 1e-14 (the mouse's impulses are small)
    # changed nothing.
    engine_parameters:
      numSubSteps: 1
      numSolverIterations: 50
    # changeDynamics: pybullet's default linear/angular damping (0.04 1/s) is kept: it is
    # mass-proportional drag, a time constant of 25 s, no drag to speak of for a 34 g mouse over 2 s
    # (measured at 1 sub-step: 0 made the leak worse, 25.4 instead of 17.4 deg).
