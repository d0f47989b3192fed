# The whole mouse for locomotion studies in MuJoCo, where speed matters more than the digits and the
# tail's tip (issue 16: the peers, dm_control's rodent and MyoSuite's myoLegs, run at ~8x realtime).
# Welded at the standing rest pose (`reduce`): the 40 digit DoFs and the tail beyond its 4th vertebra
# (57 of its 69 DoFs). Everything the 120 muscles span is kept but the digits, whose muscles then
# act on the carpus / tarsus. The spine keeps its flexions, the lumbar spine all three axes, the head
# its three; the thoracic and cervical bending and axial rotation are welded too. 223 -> 84 DoFs.
schema: mbuild-recipe/1
extends: mouse.yaml
name: mouse-locomotion
description: >-
  The whole-body mouse with the digits and the distal tail welded at the standing rest pose, for fast
  MuJoCo locomotion runs (84 of 223 DoFs).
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
    # The thoracic and cervical lateral bending and axial rotation (42 DoFs, ranges +-5 deg per joint,
    # no muscle on them): the chain from the free root to the head was 90 DoFs deep, and every DoF
    # on it costs the mass matrix and the constraint solver a row as long as its depth. Flexion, which
    # a gait's back and neck use most, stays at every joint, and the lumbar spine and head keep all
    # three axes. 126 -> 84 DoFs: stand-controller RTF 4.6 -> 10.3 in benchmarks/simulate.py (the rodent
    # 20.3 and 22.5 in the same runs; MuJoCo CPU time: 0.23 -> 0.46 of the rodent's)
    - Thoracic*_bending
    - Thoracic*_rotation
    - Cervical*_bending
    - Cervical*_rotation
