# Landmark-based affine registration of the Charles et al. hindlimb bones onto this model's
# (paper §II-C2a: pelvis, femur, tibia and the pedal bones). The landmarks are not typed in: each
# bone's `procedure` derives them by code from the bone's points and its joint centres, the same
# way on both models, so that the procedure works on a new mesh. See mbuild/stages/register.py.
#
# Each model states its anatomical directions in its own frame at the zero pose: `lateral` points
# from the midline to the right side, `cranial` towards the head. A bone's anatomical frame is
# e1 = proximal -> distal joint centre (for the pelvis: cranial), e2 = lateral made orthogonal to e1,
# e3 = e1 x e2.
charles:
  model: charles-hindlimb/charles_hindlimb.osim
  lateral: [0, 0, 1]
  cranial: [1, 0, 0]
mouse:
  lateral: [1, 0, 0]
  cranial: [0, 1, 0]
bones:
  pelvis:
    procedure: pelvis
    charles: {body: Pelvis, points: charles-hindlimb/points/Pelvis_r.xyz, hip: Thigh_r}
    # the mouse pelvis is whole (both hemipelves and the sacrum): only its right hemipelvis is used,
    # cut by the mid-sagittal plane between the two hips, without the sacral vertebrae
    mouse: {bodies: [Pelvis], hip: RFemur, half: right, other_hip: LFemur}
  femur:
    procedure: long_bone_femur
    charles: {body: Thigh_r, points: charles-hindlimb/points/femur_r.xyz, distal: Leg_r}
    mouse: {bodies: [RFemur], distal: RTibia}
  tibia:
    procedure: long_bone_tibia
    charles: {body: Leg_r, points: charles-hindlimb/points/tibfib_r.xyz, distal: Foot_r}
    mouse: {bodies: [RTibia], distal: RTarsus}
  pedal:
    # Charles's foot is one body; this model's is a tarsus and five metatarsals (and phalanges),
    # registered together in the tarsus frame at the zero pose
    procedure: foot
    # the warp holds the heel (the calcaneal tuber, where the triceps surae insert) as well as the
    # joint centres: from the surface pairs alone it lands 1.6-1.8 mm off, and MG's ankle moment
    # arm (Fig. 6) is 0.052 of thigh length from Charles's instead of 0.035
    warp_holds: [heel]
    charles: {body: Foot_r, points: charles-hindlimb/points/foot_r.xyz, distal: Toes_r}
    mouse: {bodies: [RTarsus, RMetatarsus1, RMetatarsus2, RMetatarsus3, RMetatarsus4, RMetatarsus5],
            distal: [RBPhalange1, RBPhalange2, RBPhalange3, RBPhalange4, RBPhalange5]}
# where the transferred points of each Charles body may land (the nearest of these bones' surfaces)
targets:
  Torso: [Pelvis, Lumbar1, Lumbar2, Lumbar3, Lumbar4, Lumbar5, Lumbar6]
  Pelvis: [Pelvis]
  Thigh_r: [RFemur]
  Leg_r: [RTibia]
  Foot_r: [RTarsus, RMetatarsus1, RMetatarsus2, RMetatarsus3, RMetatarsus4, RMetatarsus5]
  Toes_r: [RBPhalange1, RBPhalange2, RBPhalange3, RBPhalange4, RBPhalange5, RMetatarsus1, RMetatarsus2,
           RMetatarsus3, RMetatarsus4, RMetatarsus5]
# which registration carries each Charles body's points
carried_by: {Torso: pelvis, Pelvis: pelvis, Thigh_r: femur, Leg_r: tibia, Foot_r: pedal, Toes_r: pedal}
# the joints whose Charles posture is reproduced here: [this model's child bone, Charles child body,
# Charles parent body]; the bone's DoFs are solved so that it sits relative to its parent as the
# registered Charles child does relative to the registered Charles parent
pose_chain:
  - [RFemur, Thigh_r, Pelvis]
  - [RTibia, Leg_r, Thigh_r]
  - [RTarsus, Foot_r, Leg_r]
  - [RBPhalange1, Toes_r, Foot_r]
  - [RBPhalange2, Toes_r, Foot_r]
  - [RBPhalange3, Toes_r, Foot_r]
  - [RBPhalange4, Toes_r, Foot_r]
  - [RBPhalange5, Toes_r, Foot_r]
