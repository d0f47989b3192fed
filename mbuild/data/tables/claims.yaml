# The paper's checkable claims (Results, figure captions, Tables 1-2), typed from the paper: its
# words, where they stand, and the paper's value or set. The model's side is never typed here:
# mbuild/analysis/claims.py computes it from the analyses by the `query` (what to compute) and the
# `kind` (how to compare; the rules are in claims.py's docstring).
# Muscle names are the paper's abbreviations; GM and BFP stand for any of their heads.
source: "Whole-body musculoskeletal model of the mouse (Results, Figs 5-11, Tables 1-2)"
claims:
  # --- counts, mass, lengths -------------------------------------------------------------------
  - {id: bones, where: "§II-B1, Table 1", words: "In total, the model consists of 108 bones", kind: number, query: "count:bones", paper: 108, tol: 0}
  - {id: joints, where: "§II-B2", words: "the mouse model consists of 225 rotational joints", kind: number, query: "count:joints", paper: 225, tol: 0}
  - {id: mass, where: "§II-B5", words: "total mass 34.32 g", kind: number, query: "mass_kg", paper: 0.03432, tol: 0.01}
  - {id: nose_to_tail, where: "§II-B5", words: "nose to tail 16.9 cm in the neutral pose", kind: number, query: "nose_to_tail_m", paper: 0.169, tol: 0.02}
  - {id: hind_muscles, where: "Fig. 5 caption", words: "right hindlimb showing the attachment of 42 muscle-tendon units", kind: number, query: "count:hindlimb_muscles", paper: 42, tol: 0}
  - {id: fore_muscles, where: "Fig. 5 caption; §II-C2b", words: "right forelimb showing the attachment of 17 muscle-tendon units", kind: number, query: "count:forelimb_muscles", paper: 17, tol: 0}
  - {id: thigh, where: "Fig. 6 caption", words: "thigh_current = 24.5 mm", kind: number, query: "thigh_length_m", paper: 0.0245, tol: 0.02}
  # --- Table 1 ranges (the limb rows) ------------------------------------------------------------
  - {id: t1_hip_flexion, where: "Table 1", words: "Hip extension-flexion -30 to 50 deg", kind: range, query: "range:RHip_flexion", paper: [-30, 50]}
  - {id: t1_hip_adduction, where: "Table 1", words: "Hip abduction-adduction -40 to 20 deg", kind: range, query: "range:RHip_adduction", paper: [-40, 20]}
  - {id: t1_hip_rotation, where: "Table 1", words: "Hip external-internal rotation -10 to 30 deg", kind: range, query: "range:RHip_rotation", paper: [-10, 30]}
  - {id: t1_knee, where: "Table 1; Fig. 2 caption", words: "the knee joint is defined to operate between -145.0 and -45.0 (Table 1: -40)", kind: range, query: "range:RKnee_flexion", paper: [-145, -40]}
  - {id: t1_shoulder_adduction, where: "Table 1", words: "Shoulder abduction-adduction -36 to 3 deg", kind: range, query: "range:RShoulder_adduction", paper: [-36, 3]}
  - {id: t1_shoulder_rotation, where: "Table 1", words: "Shoulder external-internal rotation -40 to 14 deg", kind: range, query: "range:RShoulder_rotation", paper: [-40, 14]}
  - {id: t1_elbow, where: "Table 1", words: "Elbow extension-flexion 60 to 153 deg", kind: range, query: "range:RElbow_flexion", paper: [60, 153]}
  - {id: t1_supination, where: "Table 1", words: "Elbow supination-pronation -5 to 30 deg", kind: range, query: "range:RElbow_supination", paper: [-5, 30]}
  # --- Table 2 -----------------------------------------------------------------------------------
  - {id: t2_hind_fmax, where: "§III, Table 2 note (a)", words: "For hindlimb muscles, F_max ... directly taken from Charles et al.", kind: fraction, query: "table2_match:hindlimb:f_max", paper: 1.0}
  - {id: t2_hind_pennation, where: "§III, Table 2 note (d)", words: "pennation angle (alpha_o) directly taken from Charles et al.", kind: fraction, query: "table2_match:hindlimb:pennation", paper: 1.0}
  - {id: t2_hind_lopt, where: "§III, Table 2 note (b)", words: "l_opt from Charles' model scaled to account for the differences in model dimensions", kind: fraction, query: "table2_match:hindlimb:l_opt", paper: 1.0}
  - {id: t2_hind_lslack, where: "§III, Table 2 note (c)", words: "l_slack from Charles' model scaled", kind: fraction, query: "table2_match:hindlimb:l_slack", paper: 1.0}
  - {id: t2_fore_fmax, where: "§III, Table 2 note (a)", words: "forelimb F_max = PCSA (Mathewson) x 0.3 N/mm^2", kind: fraction, query: "table2_match:forelimb:f_max", paper: 1.0}
  - {id: t2_fore_lslack, where: "§III; §II-C3b", words: "forelimb l_slack optimized (modified Manal and Buchanan)", kind: fraction, query: "table2_match:forelimb:l_slack", paper: 1.0}
  - {id: t2_ratio, where: "Table 2 column (e)", words: "ratio l_slack / l_opt", kind: fraction, query: "table2_ratio_consistent", paper: 1.0}
  - {id: t2_sol, where: "Table 2", words: "Soleus F_max 0.59 N (taken from Charles et al.)", kind: number, query: "f_max:SOL", paper: 0.59, tol: 0.02}
  # --- Fig. 6 ------------------------------------------------------------------------------------
  - {id: fig6_pect, where: "§III-A, Fig. 6A", words: "moment-arms from the two models are in good quantitative and qualitative agreement (PECT, hip)", kind: agreement, query: "fig6:PECT", paper: 0.1}
  - {id: fig6_bfa, where: "§III-A, Fig. 6A", words: "good agreement (BFA, hip)", kind: agreement, query: "fig6:BFA", paper: 0.1}
  - {id: fig6_sm, where: "§III-A, Fig. 6B", words: "good agreement (SM, knee)", kind: agreement, query: "fig6:SM", paper: 0.1}
  - {id: fig6_vi, where: "§III-A, Fig. 6B", words: "good agreement (VI, knee)", kind: agreement, query: "fig6:VI", paper: 0.1}
  - {id: fig6_mg, where: "§III-A, Fig. 6C", words: "good agreement (MG, ankle)", kind: agreement, query: "fig6:MG", paper: 0.1}
  - {id: fig6_ta, where: "§III-A, Fig. 6C", words: "good agreement (TA, ankle)", kind: agreement, query: "fig6:TA", paper: 0.1}
  # --- Fig. 7, hindlimb (§III-B1) ------------------------------------------------------------------
  - {id: hipflex_arm, where: "§III-B1, Fig. 7A", words: "For hip flexion, iliacus, psoas major, psoas minor, and rectus femoris have the maximal moment-arms", kind: top, query: "arm:hip flexion", paper: [ILI, PMA, PMI, RF]}
  - {id: hipflex_moment, where: "§III-B1, Fig. 7B", words: "rectus femoris ... exhibits the highest moment towards hip flexion", kind: first, query: "moment:hip flexion", paper: RF}
  - {id: hipext_arm, where: "§III-B1, Fig. 7A", words: "For hip extension, AL, AB, QF, BFP, SM and ST have the dominant moment-arms", kind: top, query: "arm:hip extension", paper: [AL, AB, QF, BFP, SM, ST]}
  - {id: hipext_moment, where: "§III-B1, Fig. 7B", words: "by moment ... quadratus femoris, semimembranosus, and semitendinosus are the dominant muscles", kind: top, query: "moment:hip extension", paper: [QF, SM, ST]}
  - {id: hipflex_single, where: "§III-B1, Fig. 7A", words: "all hip flexors except psoas major, psoas minor, iliacus, and rectus femoris have zero-crossings", kind: set, query: "single:hip flexion", paper: [PMA, PMI, ILI, RF]}
  - {id: hipabd_arm, where: "§III-B1", words: "gluteus maximus muscle has the highest moment-arm to abduct the hip", kind: first, query: "arm:hip abduction", paper: GM}
  - {id: hipabd_moment, where: "§III-B1", words: "semimembranosus along with gluteus maximus also strongly contributes to hip abduction moments", kind: top, query: "moment:hip abduction", paper: [SM, GM]}
  - {id: hipadd_arm, where: "§III-B1", words: "For hip adduction, AB, AL, AM, GA and GP are the dominant adductors (moment-arms)", kind: top, query: "arm:hip adduction", paper: [AB, AL, AM, GA, GP]}
  - {id: hipadd_moment, where: "§III-B1", words: "Considering moments, quadratus femoris and rectus femoris dominate", kind: top, query: "moment:hip adduction", paper: [QF, RF]}
  - {id: hipext_rot_arm, where: "§III-B1", words: "For hip external rotators quadratus femoris has the most significant moment-arm", kind: first, query: "arm:hip external rotation", paper: QF}
  - {id: hipext_rot_moment, where: "§III-B1", words: "... and moment in the group (QF, hip external rotation)", kind: first, query: "moment:hip external rotation", paper: QF}
  - {id: hipint_rot_arm, where: "§III-B1", words: "gluteus maximus has the largest ... moment-arm among the hip internal rotators", kind: first, query: "arm:hip internal rotation", paper: GM}
  - {id: hipint_rot_moment, where: "§III-B1", words: "gluteus maximus has the largest moment ... among the hip internal rotators", kind: first, query: "moment:hip internal rotation", paper: GM}
  - {id: kneeflex_arm, where: "§III-B1", words: "For knee flexion, ST, BFP, GA, GP, SM have the strongest moment-arms", kind: top, query: "arm:knee flexion", paper: [ST, BFP, GA, GP, SM]}
  - {id: kneeflex_moment, where: "§III-B1", words: "semimembranosus and semitendinosus show the largest moments followed by lateral gastrocnemius", kind: top, query: "moment:knee flexion", paper: [SM, ST, LG], ordered: true}
  - {id: kneeext_arm, where: "§III-B1", words: "For knee extension, RF, VI, VL and VM have the largest moment-arms", kind: top, query: "arm:knee extension", paper: [RF, VI, VL, VM]}
  - {id: kneeext_moment, where: "§III-B1", words: "rectus femoris exerted the largest moment, followed by vastus lateralis and lateral gastrocnemius", kind: top, query: "moment:knee extension", paper: [RF, VL, LG], ordered: true}
  - {id: plantar_arm, where: "§III-B1", words: "soleus and plantaris having the largest moment-arms (plantarflexion)", kind: top, query: "arm:ankle plantarflexion", paper: [SOL, PLANT]}
  - {id: plantar_moment, where: "§III-B1", words: "lateral gastrocnemius overshadows all the other ankle plantarflexors", kind: first, query: "moment:ankle plantarflexion", paper: LG}
  - {id: dorsi_arm, where: "§III-B1", words: "For ankle dorsiflexion, tibialis anterior exhibits the strongest moment-arm", kind: first, query: "arm:ankle dorsiflexion", paper: TA}
  - {id: dorsi_moment, where: "§III-B1", words: "... and moment (TA, dorsiflexion)", kind: first, query: "moment:ankle dorsiflexion", paper: TA}
  - {id: evert_arm, where: "§III-B1", words: "Among ankle evertors, peroneus digiti quarti and peroneus longus show the largest moment-arm", kind: top, query: "arm:ankle eversion", paper: [PDQA, PL]}
  - {id: evert_moment, where: "§III-B1", words: "flexor digitorum longus and peroneus longus ... significantly contribute to the moments", kind: top, query: "moment:ankle eversion", paper: [FDL, PL]}
  - {id: invert, where: "§III-B1", words: "For ankle inversion, medial gastrocnemius has the highest moment-arm and moment", kind: first, query: "arm:ankle inversion", paper: MG}
  - {id: ankle_abd_arm, where: "§III-B1", words: "PDQA, PL and PB have large moment-arms for ankle abduction", kind: top, query: "arm:ankle abduction", paper: [PDQA, PL, PB]}
  - {id: ankle_add_arm, where: "§III-B1", words: "MG, PLANT and SOL have significant moment-arms in the ankle adduction group", kind: top, query: "arm:ankle adduction", paper: [MG, PLANT, SOL]}
  # --- Fig. 7, forelimb (§III-B2) -----------------------------------------------------------------
  - {id: sh_retract, where: "§III-B2", words: "Shoulder retraction is actuated by the long head of biceps brachii", kind: set, query: "acting:shoulder extension", paper: [BBL]}
  - {id: sh_protract, where: "§III-B2", words: "shoulder protraction is actuated by coracobrachialis and the lateral head of triceps brachii", kind: set, query: "acting:shoulder flexion", paper: [COR, TBL]}
  - {id: sh_abd, where: "§III-B2", words: "COR, BBL and TBL contribute similarly to shoulder abduction", kind: set, query: "acting:shoulder abduction", paper: [COR, BBL, TBL]}
  - {id: sh_add, where: "§III-B2", words: "shoulder adduction is possible in the model only due to the zero-crossing of BBL and TBL", kind: set, query: "acting:shoulder adduction", paper: [BBL, TBL]}
  - {id: sh_extrot, where: "§III-B2", words: "For shoulder external rotation, COR and TBL act, TBL dominating", kind: first, query: "arm:shoulder external rotation", paper: TBL}
  - {id: sh_introt, where: "§III-B2", words: "The long head of biceps brachii alone acts on the shoulder-internal-rotation joint function", kind: set, query: "acting:shoulder internal rotation", paper: [BBL]}
  - {id: el_flex_arm, where: "§III-B2", words: "elbow-flexors BBL and ECRL have the largest moment-arms", kind: top, query: "arm:elbow flexion", paper: [BBL, ECRL]}
  - {id: el_flex_moment, where: "§III-B2", words: "long head of biceps brachii has the largest maximal moment followed by short head", kind: top, query: "moment:elbow flexion", paper: [BBL, BBS], ordered: true}
  - {id: el_ext_moment, where: "§III-B2", words: "the long head of triceps brachii exerting the largest maximal moment (extension)", kind: first, query: "moment:elbow extension", paper: TBO}
  - {id: el_no_pronator, where: "§III-B2", words: "In the current model, we did not include any elbow-pronator muscles", kind: set, query: "acting:elbow pronation", paper: []}
  - {id: el_sup_arm, where: "§III-B2", words: "For elbow supination, ECRL has the largest moment-arm, followed by BBS, ECRB and FCU", kind: top, query: "arm:elbow supination", paper: [ECRL, BBS, ECRB, FCU], ordered: true}
  - {id: el_sup_moment, where: "§III-B2", words: "BBS becomes the most dominant muscle for elbow supination (moments), followed by ECRL and FCU", kind: top, query: "moment:elbow supination", paper: [BBS, ECRL, FCU], ordered: true}
  - {id: wr_ext_arm, where: "§III-B2", words: "ECRB, ECRL and ECU having the most dominant moment-arms (the wrist 'flexor' sentence: extension)", kind: top, query: "arm:wrist extension", paper: [ECRB, ECRL, ECU]}
  - {id: wr_ext_moment, where: "§III-B2", words: "ECU has the strongest moment followed by ECRL and ECRB", kind: top, query: "moment:wrist extension", paper: [ECU, ECRL, ECRB], ordered: true}
  - {id: wr_flex_arm, where: "§III-B2", words: "Three muscles act on wrist-flexion, of which 'peroneus longus' (PLO) has the highest moment-arm followed by FCU", kind: top, query: "arm:wrist flexion", paper: [PLO, FCU], ordered: true}
  - {id: wr_abd_arm, where: "§III-B2", words: "FCR, FCU and PLO have the strongest moment-arms for wrist abduction", kind: top, query: "arm:wrist abduction", paper: [FCR, FCU, PLO]}
  - {id: wr_abd_moment, where: "§III-B2", words: "the strongest moments are exerted by FCU, followed by FCR (abduction)", kind: top, query: "moment:wrist abduction", paper: [FCU, FCR], ordered: true}
  - {id: wr_add_arm, where: "§III-B2", words: "wrist adduction: ECU has the strongest moment-arm followed by ECRB and ECRL", kind: top, query: "arm:wrist adduction", paper: [ECU, ECRB, ECRL], ordered: true}
  - {id: wr_add_moment, where: "§III-B2", words: "For moments, ECU has the highest moment followed by ECRB (adduction)", kind: top, query: "moment:wrist adduction", paper: [ECU, ECRB], ordered: true}
  - {id: wr_ecrl_cross, where: "§III-B2", words: "ECRL has a zero-crossing such that it influences both wrist abduction and adduction", kind: set, query: "both:wrist abduction:ECRL", paper: [ECRL]}
  # --- Fig. 8 --------------------------------------------------------------------------------------
  - {id: fig8_gm, where: "§III-C, Fig. 8", words: "Gluteus maximus in the hindlimb is the only muscle that operates completely in the active region", kind: set, query: "fig8:active only:hindlimb", paper: [GM]}
  - {id: fig8_fore_active, where: "§III-C, Fig. 8", words: "BBS, BRA, ECR and EIP in the forelimb exhibit operation only in the active region", kind: set, query: "fig8:active only:forelimb", paper: [BBS, BRA, ECRB, ECRL, EIP1, EIP2]}
  - {id: fig8_hind_passive, where: "§III-C, Fig. 8", words: "EDL, EHL, PDQA and PT operate only in the passive region", kind: set, query: "fig8:passive only:hindlimb", paper: [EDL, EHL, PDQA, PT]}
  - {id: fig8_pqu, where: "§III-C, Fig. 8", words: "Pronator quadratus is the only muscle in the forelimb that operates only in the passive region", kind: set, query: "fig8:passive only:forelimb", paper: [PQU]}
  - {id: fig8_single_shorter, where: "§III-C", words: "Muscles that span over single joints tend to have shorter range of operation", kind: number, query: "fig8_single_vs_multi", paper: 1.0, tol: 0}
  # --- Fig. 9 / 10 ---------------------------------------------------------------------------------
  - {id: fig9_fmax_hipknee, where: "§IV (discussion of Fig. 9)", words: "F_max dominant for hip-only and knee-only muscles (ratio < 1 -> F_max)", kind: fraction, query: "fig9:fmax_dominant:Hip,Knee", paper: 1.0}
  - {id: fig9_ratio_rule, where: "§IV (discussion of Fig. 9)", words: "Muscles with l_slack/l_opt < 1 are more sensitive to F_max, > 1 to l_slack", kind: fraction, query: "fig9:ratio_rule", paper: 1.0}
  - {id: fig9_pennation, where: "§III-D2", words: "We do not show the results for alpha_o, since no joint moment exhibited a significant sensitivity", kind: fraction, query: "fig9:pennation_small", paper: 1.0}
  - {id: fig9_one_point, where: "§III-D1", words: "the majority of muscle joint moment-arms are highly sensitive to either P_WO or P_WI and only very few to both", kind: fraction, query: "fig9:one_point", paper: 1.0}
  - {id: fig10_ga, where: "§III-D1, Fig. 10", words: "GA: HF and HA sensitive to P_WO; HR and KF to P_WI", kind: fraction, query: "fig9:ga_points", paper: 1.0}
  # --- Fig. 11 -------------------------------------------------------------------------------------
  - {id: fig11_hip_cross, where: "§IV, Fig. 11A,B", words: "in addition to pectineus we have AB, GEM, GM (ventral), OE, OI and QF with zero-crossing (hip flexion)", kind: set, query: "crossing:RHip_flexion", paper: [PECT, AB, GEM, GM, OE, OI, QF]}
