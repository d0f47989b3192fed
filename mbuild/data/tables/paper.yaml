# Scalar facts reported by the paper, typed from it: targets that mbuild's results are compared
# against in the validation report (never copied into outputs).
bones: 108                     # §II-B1
joints: 225                    # §II-B2, as released: 223 revolute DoFs + 2 fixed joints
revolute_dofs: 223
total_mass_kg: 0.03432         # §II-B5
nose_to_tail_m: 0.1690         # §II-B5, "in the neutral pose"
thigh_length_m: 0.0245         # Fig. 6 caption (this model's femur)
