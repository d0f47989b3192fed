# Paper Table 1: joint ranges of motion (degrees), typed from the paper as printed.
# Each entry maps a DoF name pattern of the released skeleton (regular expression, L/R prefix
# included) to the Table 1 row. Rows the released skeleton lacks (Jaw) are kept for the record.
# Table 1 lists Thoracic{1-6} and Cervical{1-6}; the skeleton has 13 and 8: the rows are applied to all.
source: "Whole-body musculoskeletal model of the mouse, Table 1"
rows:
  - {dof: '[LR]Hip_flexion',           joint: Hip,      motion: extension-flexion,           range: [-30.0, 50.0]}
  - {dof: '[LR]Hip_adduction',         joint: Hip,      motion: abduction-adduction,         range: [-40.0, 20.0]}
  - {dof: '[LR]Hip_rotation',          joint: Hip,      motion: external-internal rotation,  range: [-10.0, 30.0]}
  - {dof: '[LR]Knee_flexion',          joint: Knee,     motion: flexion-extension,           range: [-145.0, -40.0]}
  - {dof: '[LR]Ankle_flexion',         joint: Ankle,    motion: plantarflexion-dorsiflexion, range: [-50.0, -50.0]}
  - {dof: '[LR]Ankle_inversion',       joint: Ankle,    motion: inversion-eversion,          range: [-30.0, 50.0]}
  - {dof: '[LR]Ankle_adduction',       joint: Ankle,    motion: abduction-adduction,         range: [-10.0, 30.0]}
  - {dof: '[LR]Metatarsus\d_flexion',  joint: MTP,      motion: extension-flexion,           range: [-5.0, -5.0]}
  - {dof: '[LR]BPhalange\d_flexion',   joint: Phalange, motion: extension-flexion,           range: [-5.0, 5.0]}
  - {dof: '[LR]Shoulder_flexion',      joint: Shoulder, motion: retraction-protraction,      range: [-45.0, 45.0]}
  - {dof: '[LR]Shoulder_adduction',    joint: Shoulder, motion: abduction-adduction,         range: [-36.0, 3.0]}
  - {dof: '[LR]Shoulder_rotation',     joint: Shoulder, motion: external-internal rotation,  range: [-40.0, 14.0]}
  - {dof: '[LR]Elbow_flexion',         joint: Elbow,    motion: extension-flexion,           range: [60.0, 153.0]}
  - {dof: '[LR]Elbow_supination',      joint: Elbow,    motion: supination-pronation,        range: [-5.0, 30.0]}
  - {dof: '[LR]Wrist_flexion',         joint: Wrist,    motion: extension-flexion,           range: [-20.0, 50.0]}
  - {dof: '[LR]Wrist_adduction',       joint: Wrist,    motion: abduction-adduction,         range: [-10.0, 10.0]}
  - {dof: '[LR]MetaCarpus\d_flexion',  joint: MTC,      motion: extension-flexion,           range: [-5.0, 5.0]}
  - {dof: '[LR]FPhalange\d_flexion',   joint: Phalange, motion: extension-flexion,           range: [-5.0, 5.0]}
  - {dof: 'Lumbar\d_flexion',          joint: Lumbar,   motion: flexion-extension,           range: [-6.0, 6.0]}
  - {dof: 'Lumbar\d_bending',          joint: Lumbar,   motion: lateral bending,             range: [-5.0, 5.0]}
  - {dof: 'Thoracic\d+_flexion',       joint: Thoracic, motion: flexion-extension,           range: [-5.0, 5.0]}
  - {dof: 'Thoracic\d+_bending',       joint: Thoracic, motion: lateral bending,             range: [-5.0, 5.0]}
  - {dof: 'Cervical\d_flexion',        joint: Cervical, motion: flexion-extension,           range: [-9.0, 9.0]}
  - {dof: 'Cervical\d_bending',        joint: Cervical, motion: lateral bending,             range: [-5.0, 5.0]}
  - {dof: 'Head_flexion',              joint: Head,     motion: flexion-extension,           range: [-50.0, 50.0]}
  - {dof: 'Jaw_flexion',               joint: Jaw,      motion: flexion-extension,           range: [0.0, 30.0]}
  - {dof: 'Tail\d+_flexion',           joint: Tail,     motion: flexion-extension,           range: [-10.0, 10.0]}
  - {dof: 'Tail\d+_bending',           joint: Tail,     motion: lateral bending,             range: [-10.0, 10.0]}
