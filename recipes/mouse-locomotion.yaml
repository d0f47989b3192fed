# The whole mouse for locomotion studies in MuJoCo, where speed matters more than the digits and the
# tail's tip (issue 16: the peers, dm_control's rodent and MyoSuite's myoLegs, run at ~8x realtime).
# Welded at the standing rest pose (`reduce`): the 40 digit DoFs and the tail beyond its 4th vertebra
# (57 of its 69 DoFs). Everything the 120 muscles span is kept but the digits, whose muscles then
# act on the carpus / tarsus; the spine and neck keep all their DoFs. 223 -> 126 DoFs.
schema: mbuild-recipe/1
extends: mouse.yaml
name: mouse-locomotion
description: >-
  The whole-body mouse with the digits and the distal tail welded at the standing rest pose, for fast
  MuJoCo locomotion runs (126 of 223 DoFs).
validate:
  # the paper's counts (225 joints) do not apply to a reduced model
  paper: false
reduce:
  weld:
    # Digits: every metacarpal, metatarsal and phalanx flexion (40 DoFs, ranges +-5 deg, principal
    # moments 2e-14 .. 2e-12 kg m^2): the lightest DoFs, which need armature to integrate at all
    - ?MetaCarpus*
    - ?FPhalange*
    - ?Metatarsus*
    - ?BPhalange*
    # Tail beyond Tail4: no muscle acts on it and it carries 3 % of the mass; its deep chain (69 DoFs
    # below the pelvis) is a third of the mass matrix's non-zeros
    - Tail[5-9]_*
    - Tail[12][0-9]_*
