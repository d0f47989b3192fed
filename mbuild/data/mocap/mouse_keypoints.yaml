# Which keypoint of the shared motion capture (mocap/mouse_mocap_frames_0000-1799.h5, 34 keypoints
# from stac-mjx) sits on which body of THIS model (recipes/mouse.yaml's build: body names as in
# mouse.xml), and where on it: `offset` in metres in the body's frame. Every body frame of the built
# model is parallel to the world at the zero pose (x to the right, y cranial, z dorsal), so an offset
# reads as right / forward / up from the body's joint. The initial offsets come from the bone meshes'
# extents at the zero pose (see the reasons); `mbuild track` refits them once over a subset of frames.
#
# Compared with stac-mjx's own pairs (../shared/data/mocap/stac_mjx_mouse_config.yaml), a starting fact:
#  - Trunk / Spine: stac-mjx puts Trunk on Thoracic1 and Spine on Thoracic13. In the data Spine is the
#    anterior one (median 61 mm ahead of the tail base, the shoulders at 69) and Trunk the posterior one
#    (26 mm ahead), so Spine goes on an anterior thoracic vertebra and Trunk on a lumbar one.
#  - Lisfranc / MTP: stac-mjx puts Lisfranc on the toe (BPhalange3) and MTP on the tarsus. In the data,
#    both sides, the order from the heel is Heel (0) -> Lisfranc (3.6 mm) -> MTP (9.3 mm), as anatomy says:
#    Lisfranc is the tarsometatarsal joint (base of the metatarsal), MTP the metatarsophalangeal joint.
#  - Wrist / Forepaw: stac-mjx puts both on the third metacarpal; here the wrist is the carpus (so wrist
#    flexion moves the forepaw keypoint and not the wrist's).
#  - Tail: stac-mjx puts TTI and Tail_0 both on Tail1, but in the data Tail_0 is 21 mm down the tail from
#    TTI. The tail keypoints go on the vertebra at the same fraction of the tail's length (the data's
#    tail, TTI -> TailTip along the keypoints, is 102 mm; the model's 79 mm).
#  - Knee on the tibia's head and Heel on the tarsus (the calcaneus), not on the femur / tibia.
schema: mbuild-keypoint-map/1
model: recipes/mouse.yaml
data: mocap/mouse_mocap_frames_0000-1799.h5
# the root is placed first by a rigid fit of these (they move least against each other)
trunk: [TTI, Hip_L, Hip_R, Trunk, Spine, Shoulder_L, Shoulder_R, Neck]
# paw keypoints: their lowest points over the clip give the floor plane and the vertical
floor: [Forepaw_L, Forepaw_R, Heel_L, Heel_R, Lisfranc_L, Lisfranc_R, MTP_L, MTP_R]
keypoints:
  # head: the skull mesh spans y 66.3..88.6 mm, x +-6.6, z -4.1..9.7 mm (Head origin at y 67, z 0.9)
  Nose: {body: Head, offset: [0.0, 0.0225, 0.0015]}        # tip of the snout, just beyond the nasal bones' tip (y 88.6 mm)
  Eye_L: {body: Head, offset: [-0.0045, 0.0095, 0.0040]}   # the orbit, 14 mm behind the nose in the data, eyes 10 mm apart
  Eye_R: {body: Head, offset: [0.0045, 0.0095, 0.0040]}    # mirror of Eye_L
  Ear_L: {body: Head, offset: [-0.0110, 0.0010, 0.0080]}   # the pinna, dorsolateral behind the skull (ears 32 mm apart in the data)
  Ear_R: {body: Head, offset: [0.0110, 0.0010, 0.0080]}    # mirror of Ear_L
  Head: {body: Head, offset: [0.0, 0.0020, 0.0100]}        # top of the skull between the ears (interparietal), 26 mm behind the nose in the data
  Neck: {body: Cervical8, offset: [0.0, 0.0, 0.0060]}      # dorsal neck skin where the neck meets the shoulders (9 mm behind Head in the data)
  # trunk: vertebral bodies at z ~0.7 mm, spinous processes up to z 3.9 mm, skin a few mm above
  Spine: {body: Thoracic3, offset: [0.0, 0.0, 0.0050]}     # dorsal midline over the anterior thoracic spine (61 of 69 mm from tail base to shoulders)
  Trunk: {body: Lumbar3, offset: [0.0, 0.0, 0.0050]}       # dorsal midline over the lumbar spine (26 mm ahead of the tail base in the data)
  TTI: {body: Tail1, offset: [0.0, -0.0010, 0.0020]}       # tail-trunk intersection: dorsal skin at the first caudal vertebra
  Tail_0: {body: Tail8, offset: [0.0, 0.0, 0.0]}           # 21/102 of the tail: Tail8 starts 15.5 of 79 mm down the model's tail
  Tail_1: {body: Tail11, offset: [0.0, -0.0024, 0.0]}      # 40/102 of the tail: 30.8 mm down the model's, in Tail11 (starts at 28.4)
  Tail_2: {body: Tail14, offset: [0.0, -0.0010, 0.0]}      # 56/102: 43.4 mm, in Tail14 (starts at 42.4)
  Tail_3: {body: Tail17, offset: [0.0, -0.0010, 0.0]}      # 73/102: 56.6 mm, in Tail17 (starts at 55.6)
  Tail_4: {body: Tail20, offset: [0.0, -0.0014, 0.0]}      # 88/102: 68.2 mm, in Tail20 (starts at 66.8)
  TailTip: {body: Tail23, offset: [0.0, -0.0030, 0.0]}     # the tip: the end of the last vertebra's mesh
  # forelimbs (x < 0 is the left side)
  Shoulder_L: {body: LScapula, offset: [-0.0020, 0.0, 0.0]}    # skin over the glenohumeral joint (the scapula's joint with the humerus), lateral
  Shoulder_R: {body: RScapula, offset: [0.0020, 0.0, 0.0]}     # mirror of Shoulder_L
  Elbow_L: {body: LUlna, offset: [-0.0010, -0.0020, 0.0010]}  # the olecranon: the ulna's posterior proximal tip (mesh to y 58.9 mm)
  Elbow_R: {body: RUlna, offset: [0.0010, -0.0020, 0.0010]}   # mirror of Elbow_L
  Wrist_L: {body: LCarpus, offset: [0.0, 0.0, 0.0]}            # the radiocarpal joint (the carpus's joint with the radius)
  Wrist_R: {body: RCarpus, offset: [0.0, 0.0, 0.0]}            # mirror of Wrist_L
  Forepaw_L: {body: LMetaCarpus3, offset: [0.0, 0.0, -0.0018]} # middle of the palm: halfway along the third metacarpal (z -35.7..-39.3 mm)
  Forepaw_R: {body: RMetaCarpus3, offset: [0.0, 0.0, -0.0018]} # mirror of Forepaw_L
  # hindlimbs
  Hip_L: {body: LFemur, offset: [-0.0020, 0.0, 0.0]}           # the greater trochanter, lateral to the femoral head (the hip joint)
  Hip_R: {body: RFemur, offset: [0.0020, 0.0, 0.0]}            # mirror of Hip_L
  Knee_L: {body: LTibia, offset: [-0.0010, 0.0010, 0.0]}       # the knee: tibial head, anterolateral (patella side)
  Knee_R: {body: RTibia, offset: [0.0010, 0.0010, 0.0]}        # mirror of Knee_L
  Heel_L: {body: LTarsus, offset: [0.0, -0.0042, -0.0015]}     # the calcaneal tuber: the tarsus mesh's posterior end (y 2.3 mm, origin 6.6)
  Heel_R: {body: RTarsus, offset: [0.0, -0.0042, -0.0015]}     # mirror of Heel_L
  Lisfranc_L: {body: LMetatarsus3, offset: [0.0, 0.0, -0.0010]} # the tarsometatarsal (Lisfranc) joint: base of the third metatarsal, plantar
  Lisfranc_R: {body: RMetatarsus3, offset: [0.0, 0.0, -0.0010]} # mirror of Lisfranc_L
  MTP_L: {body: LBPhalange3, offset: [0.0, 0.0, -0.0010]}      # the third metatarsophalangeal joint: base of the toe, plantar
  MTP_R: {body: RBPhalange3, offset: [0.0, 0.0, -0.0010]}      # mirror of MTP_L
