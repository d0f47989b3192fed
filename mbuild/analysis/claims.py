"""The claims ledger: every checkable claim of the paper's Results, captions and Tables 1-2
(sources/tables/claims.yaml: the paper's words, where, and its value or set) beside the model's
value, computed here from the analyses (Figs 6-11, the build's counts), with a verdict by a stated
rule and, where the default build does not reproduce a claim, the evidence of the same claim under
other inputs computed in the same run.

Variants (the attribution runs; Figs 7, 8, 9's parameter indices and 11 recomputed for each):
  default   the build as the recipe makes it;
  table2    every muscle with Table 2's F_max, l_opt, l_slack and pennation as printed (paths kept);
  modenese  the hindlimb's l_opt and l_slack from Appendix B's least squares (Modenese), which the
            hindlimb stage computes beside the recipe's l_mt-ratio scaling;
  posture   the default parameters with the hindlimb at Charles et al.'s default pose (the pose the
            paper's Fig. 6 holds, mapped onto this skeleton by the hindlimb stage);
  charles   (moment-arm claims of the hindlimb only) Charles et al.'s own model in OpenSim at his
            pose, from the hindlimb stage's sweeps (its 'fig6_all': each muscle over its main DoF).

Verdict rules (one per kind):
  number    |model - paper| <= tol |paper| (tol 0: equal): reproduced; <= 5 tol (or 10 % for tol 0):
            partly; else not_reproduced.
  range     the model's [lower, upper] equals the paper's to 0.5 deg: reproduced; the same span
            mirrored (a sign convention) or one end equal: partly; else not_reproduced.
  fraction  the share of items satisfying the claim: >= 0.95 reproduced, >= 0.5 partly.
  agreement RMS difference of the normalised moment arms <= paper x peak (10 % of Charles's peak
            |moment arm|): reproduced; <= 3x that: partly.
  top       the model's n strongest muscles of the column (n = the paper's list length; heads of GM
            and BFP count as one): the same set (and order, if `ordered`): reproduced; at least half
            of the paper's muscles among them: partly.
  first     the column's strongest is the paper's muscle: reproduced; in the top 3: partly.
  set       the model's set equals the paper's: reproduced; Jaccard index >= 0.5: partly.
A muscle acts in a column when its maximum moment arm there is at least 1 % of the column's
strongest (Fig. 7 prints an epsilon below that). Direction labels: mbuild.analysis.directions.

Causes: a claim not reproduced by default is attributed to the first variant that reproduces it
(or improves it): 'parameters' (table2), 'parameter scaling' (modenese), 'posture', 'paths'
(Charles's own model reproduces it, this model's paths do not); when no variant changes the verdict,
'paths (by elimination)' (hindlimb: mbuild's via points) or 'paper's released paths (by elimination)'
(forelimb: the paper's attachment file); specific computed evidence is added
for the known ones (Table 2's typing of SOL, the ankle's collinear axes, the shoulder's label
convention, the paper's own inconsistencies); otherwise 'not explained by these inputs'."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from mbuild.analysis import directions, fibre_lengths, fig7
from mbuild.analysis import sensitivity as sa
from mbuild.analysis.sweeps import right_side
from mbuild.core.files import write_text
from mbuild.core.kinematics import MusclePaths, Kinematics
from mbuild.core.model import Model
from mbuild.inputs.sources import TABLES

CLAIMS = TABLES / "claims.yaml"
TABLE2 = TABLES / "table2.yaml"
PAPER = TABLES / "paper.yaml"
ACTS = 0.01  # a muscle acts in a column at >= 1 % of its strongest (Fig. 7's epsilon)
RANK = {"reproduced": 2, "partly": 1, "not_reproduced": 0, "not_checked": -1}
VARIANTS = ("default", "table2", "modenese", "posture")
FIG9_N = 1024  # Sobol base samples of the parameter indices in the variants (fixed, not converged)


def short(name: str) -> str:
    """R_GM_dorsal -> GM, R_BFP_mid -> BFP, R_ECRL -> ECRL: the paper's names."""
    s = name[2:] if name[:2] in ("R_", "L_") else name
    head = s.split("_")[0]
    return head if head in ("GM", "BFP") else s


# ---- the variants --------------------------------------------------------------------------------

def table2_rows() -> dict[str, list]:
    doc = yaml.safe_load(TABLE2.read_text())
    return {**doc["hindlimb"], **doc["forelimb"]}


def with_table2(model: Model) -> Model:
    """Every muscle in Table 2 with its F_max, l_opt, l_slack, pennation as printed."""
    t2 = table2_rows()
    out = copy.copy(model)
    out.muscles = {}
    for n, m in model.muscles.items():
        row = t2.get(n[2:])
        out.muscles[n] = m if row is None else replace(
            m, f_max=float(row[0]), l_opt=row[1] * 1e-3, l_slack=row[2] * 1e-3, pennation=np.radians(row[3]),
            v_max=10.0 * row[1] * 1e-3)
    return out


def with_modenese(model: Model) -> Model:
    """The hindlimb's l_opt, l_slack from Appendix B's least squares (the hindlimb stage's)."""
    sc = {r["muscle"]: r for r in (model.reports.hindlimb or {}).get("scaling", [])}
    out = copy.copy(model)
    out.muscles = {}
    for n, m in model.muscles.items():
        r = sc.get(n) or sc.get("R_" + n[2:])
        out.muscles[n] = m if r is None or "modenese_l_opt_m" not in r else replace(
            m, l_opt=r["modenese_l_opt_m"], l_slack=r["modenese_l_slack_m"], v_max=10.0 * r["modenese_l_opt_m"])
    return out


def charles_pose(model: Model) -> dict[str, float] | None:
    """The right hindlimb's DoFs at Charles et al.'s default pose (his coordinates at zero), from the
    hindlimb stage's mapped Fig. 6 sweeps: the sample of the PECT hip sweep at Charles's 0."""
    h = (model.reports.hindlimb or {})
    poses, curves = h.get("fig6_poses", {}), h.get("fig6", {})
    key = next((k for k in poses if k.startswith("PECT/")), None)
    if key is None:
        return None
    k = int(np.argmin(np.abs(np.asarray(curves[key]["angle_rad"]))))
    return dict(zip(poses[key]["dofs"], map(float, poses[key]["q"][k])))


def with_posture(model: Model) -> Model | None:
    pose = charles_pose(model)
    if pose is None:
        return None
    out = copy.copy(model)
    out.poses = {**model.poses, "rest": {**model.poses.get("rest", {}), **pose}}
    return out


# ---- the analyses each variant needs -------------------------------------------------------------

def analyse_variant(model: Model, n: int = 49, fig9_n: int = FIG9_N, muscles=None) -> dict:
    rows = fig7.compute(model, n=n, muscles=muscles)
    fl = fibre_lengths.compute(model, n_random=256)
    return {"fig7": rows, "fig8": fl, "fig9": parameter_dominance(model, fig9_n, muscles)}


def parameter_dominance(model: Model, n_base: int, muscles=None) -> list[dict]:
    """First-order indices of each moment (RMS over the range) to F_max, l_opt, l_slack, alpha_o at
    a fixed N: the parameter half of Fig. 9 (sensitivity.analyse_pair's, without the attachments)."""
    kin = Kinematics(model)
    out = []
    for m, dof in sa.pairs(model, None if muscles is None else [x.name for x in muscles], fig7.FIGURE_JOINTS):
        col = model.dof_names().index(dof)
        if sa.crossing_segment(MusclePaths(kin, [m]), col) is None:
            continue
        Q, w = sa.range_nodes(model, dof, 8)
        L, dL = MusclePaths(kin, [m]).lengths_and_derivatives(Q)
        arm = -dL[:, 0, col]
        Y = np.sqrt(sa.perturbed_moments(m, L[:, 0], arm, sa.samples("parameters", n_base)) ** 2 @ w)
        S, _ = sa.first_order(sa.PROBLEMS["parameters"], Y, 0)
        out.append({"muscle": m.name, "dof": dof, "f_max": float(S[0]), "l_opt": float(S[1]),
                    "l_slack": float(S[2]), "pennation": float(S[3]), "ratio": m.l_slack / m.l_opt})
    return out


# ---- the queries: the model's value of one claim -------------------------------------------------

class Facts:
    """What the queries read: the variant's analyses plus the build's counts (validation.json)."""

    def __init__(self, model: Model, analyses: dict, validation: dict | None, fig9_full: list | None = None,
                 fig11_zeros: list | None = None):
        self.model, self.a, self.v = model, analyses, validation or {}
        self.fig9_full = fig9_full
        self.cols: dict[str, dict[str, dict]] = {}
        for r in analyses["fig7"]:
            cell = self.cols.setdefault(r["function"], {}).setdefault(short(r["muscle"]), {"arm": 0.0, "moment": 0.0})
            cell["arm"] = max(cell["arm"], r["max_moment_arm_m"])
            cell["moment"] = max(cell["moment"], r["max_moment_Nm"])

    def ranked(self, function: str, what: str) -> list[tuple[str, float]]:
        col = self.cols.get(function, {})
        top = max((c["arm"] for c in col.values()), default=0.0)
        return sorted(((m, c[what]) for m, c in col.items() if c["arm"] >= ACTS * top and c["arm"] > 0),
                      key=lambda x: -x[1])

    def acting(self, function: str) -> list[str]:
        return [m for m, _ in self.ranked(function, "arm")]


def _opposite(labels: dict, function: str) -> str | None:
    for lab in labels.values():
        if lab["plus"] == function:
            return lab["minus"]
        if lab["minus"] == function:
            return lab["plus"]
    return None


def query(q: str, f: Facts, labels: dict):
    """The model's value for query string q (see claims.yaml); (value, detail)."""
    kind, _, arg = q.partition(":")
    m = f.model
    if kind == "count":
        c = f.v.get("counts", {})
        if arg == "hindlimb_muscles":
            return sum(x.group == "hindlimb" for x in right_side(m)), "right-side hindlimb muscles"
        if arg == "forelimb_muscles":
            return sum(x.group == "forelimb" for x in right_side(m)), "right-side forelimb muscles"
        return c.get(arg), f"validation.json counts.{arg}"
    if kind == "mass_kg":
        return f.v.get("inertia", {}).get("total_mass_kg"), "validation.json inertia.total_mass_kg"
    if kind == "nose_to_tail_m":
        L = f.v.get("length", {})
        rest = f", rest pose {L['pose'] * 100:.2f} cm" if "pose" in L else ""
        return L.get("zero_pose"), f"validation.json length at the zero pose (the paper's reference pose){rest}"
    if kind == "thigh_length_m":
        sk = directions.Skeleton(m, np.zeros(len(m.dof_names())))
        v = sk.vertices("RFemur")
        c = v - v.mean(axis=0)
        t = c @ np.linalg.eigh(c.T @ c)[1][:, -1]
        knee = float(np.linalg.norm(sk.centre("RTibia") - sk.centre("RFemur")))
        return float(t.max() - t.min()), f"the femur mesh's extent along its long axis (hip to knee centre {knee * 1e3:.2f} mm)"
    if kind == "range":
        d = next(x for x in m.dofs() if x.name == arg)
        return [round(float(np.degrees(d.lower)), 2), round(float(np.degrees(d.upper)), 2)], "the DoF's range (deg)"
    if kind == "f_max":
        return float(m.muscles[f"R_{arg}"].f_max), f"R_{arg}.f_max (N), from Charles et al.'s model"
    if kind == "table2_match":
        group, par = arg.split(":")
        t2 = table2_rows()
        idx = {"f_max": 0, "l_opt": 1, "l_slack": 2, "pennation": 3}[par]
        unit = {"f_max": 1.0, "l_opt": 1e-3, "l_slack": 1e-3, "pennation": np.pi / 180}[par]
        ok, off = [], []
        for x in right_side(m):
            row = t2.get(x.name[2:])
            if x.group != group or row is None:
                continue
            paper, ours = row[idx] * unit, getattr(x, par)
            good = abs(ours - paper) <= 0.02 * abs(paper) + (1e-9 if par != "pennation" else 1e-3)
            ok.append(good)
            if not good:
                off.append(f"{x.name[2:]} {ours / unit:.3g} vs {row[idx]:.3g}")
        return float(np.mean(ok)) if ok else None, (f"{sum(ok)}/{len(ok)} within 2 %" +
                                                    (f"; differ: {', '.join(off[:8])}" + (" ..." if len(off) > 8 else "") if off else ""))
    if kind == "table2_ratio_consistent":
        t2 = table2_rows()
        bad = [f"{k} {r[4]} vs {r[2] / r[1]:.2f}" for k, r in t2.items() if abs(r[4] - r[2] / r[1]) > 0.011]
        return 1.0 - len(bad) / len(t2), (f"{len(t2) - len(bad)}/{len(t2)} rows' ratio = l_slack/l_opt to 0.01"
                                          + (f"; differ: {', '.join(bad)}" if bad else ""))
    if kind == "fig6":
        c = (m.reports.hindlimb or {}).get("fig6", {})
        key = next((k for k in c if k.startswith(arg + "/")), None)
        if key is None:
            return None, "no Fig. 6 curve"
        ch, mo = np.asarray(c[key]["charles_m"]), np.asarray(c[key]["model_m"])
        th = m.reports.hindlimb["thigh_length_m"]
        ch, mo = ch / th["reference"], mo / th["model"]
        rel = float(np.sqrt(np.mean((ch - mo) ** 2)) / np.abs(ch).max())
        return rel, f"RMS difference / Charles's peak, thigh-normalised, at Charles's poses ({key})"
    if kind in ("arm", "moment"):
        r = f.ranked(arg, kind)
        return [x for x, _ in r], "; ".join(f"{x} {v * (1e3 if kind == 'arm' else 1e3):.3g}" for x, v in r[:6]) + (
            " (mm)" if kind == "arm" else " (mN m)")
    if kind == "acting":
        a = f.acting(arg)
        return a, ", ".join(a) or "none"
    if kind == "single":
        other = _opposite(labels, arg)
        both = set(f.acting(other) or [])
        s = [x for x in f.acting(arg) if x not in both]
        return s, f"act in {arg} and never in {other}: {', '.join(s)}"
    if kind == "both":
        function, muscle = arg.split(":")
        other = _opposite(labels, function)
        ok = muscle in f.acting(function) and muscle in f.acting(other)
        return [muscle] if ok else [], f"{muscle} acts in {function}: {muscle in f.acting(function)}, in {other}: {muscle in f.acting(other)}"
    if kind == "crossing":
        function = labels[arg]["plus"]
        other = labels[arg]["minus"]
        s = sorted(set(f.acting(function)) & set(f.acting(other)))
        return s, f"act in both {function} and {other}: {', '.join(s)}"
    if kind == "fig8":
        region, group = arg.split(":")
        s = sorted({short(r["muscle"]) if short(r["muscle"]) in ("GM",) else r["muscle"][2:] for r in f.a["fig8"]
                    if r["muscle"].startswith("R_") and r["group"] == group and r["region"] == region})
        return s, ", ".join(s) or "none"
    if kind == "fig8_single_vs_multi":
        rng = {r["muscle"]: r["max_norm_fibre_length"] - r["min_norm_fibre_length"] for r in f.a["fig8"]
               if r["muscle"].startswith("R_")}
        joints = {x.name: {directions.joint_of(d)[0] for d in fig7.span(m, x)} & set(fig7.FIGURE_JOINTS)
                  for x in right_side(m)}
        single = [rng[k] for k, j in joints.items() if len(j) == 1]
        multi = [rng[k] for k, j in joints.items() if len(j) > 1]
        ok = float(np.median(single) < np.median(multi))
        return ok, f"median range single-joint {np.median(single):.2f} ({len(single)}) vs multi-joint {np.median(multi):.2f} ({len(multi)})"
    if kind == "fig9":
        rows = f.a["fig9"]
        if arg.startswith("fmax_dominant"):
            groups = arg.split(":")[1].split(",")
            hipknee = [r for r in rows if _group(m, r["muscle"]) in groups]
            ok = [r["f_max"] >= max(r["l_opt"], r["l_slack"]) for r in hipknee]
            lead = {}
            for r in hipknee:
                k = max(("f_max", "l_opt", "l_slack"), key=lambda p: r[p])
                lead[k] = lead.get(k, 0) + 1
            return float(np.mean(ok)) if ok else None, f"{sum(ok)}/{len(ok)} pairs of {'/'.join(groups)}-only muscles; dominant: {lead}"
        if arg == "ratio_rule":
            ok = [(r["f_max"] >= r["l_slack"]) == (r["ratio"] < 1.0) for r in rows]
            return float(np.mean(ok)), f"{sum(ok)}/{len(ok)} pairs follow the rule (this model's own l_slack/l_opt)"
        if arg == "pennation_small":
            ok = [r["pennation"] < 0.1 for r in rows]
            return float(np.mean(ok)), f"{sum(ok)}/{len(ok)} pairs with S1(alpha_o) < 0.1; max {max(r['pennation'] for r in rows):.2f}"
        full = f.fig9_full
        if not full:
            return None, "needs analysis/fig9.csv (mbuild analyse fig9)"
        if arg == "one_point":
            ok = [abs(float(r["P_WO"]) - float(r["P_WI"])) >= 0.5 for r in full]
            return float(np.mean(ok)), f"{sum(ok)}/{len(ok)} pairs with |S1(P_WO) - S1(P_WI)| >= 0.5"
        if arg == "ga_points":
            want = {"RHip_flexion": "P_WO", "RHip_adduction": "P_WO", "RHip_rotation": "P_WI", "RKnee_flexion": "P_WI"}
            got = {r["dof"]: ("P_WO" if float(r["P_WO"]) > float(r["P_WI"]) else "P_WI") for r in full if r["muscle"] == "R_GA"}
            ok = [got.get(d) == p for d, p in want.items()]
            return float(np.mean(ok)), ", ".join(f"{d} {got.get(d)}" for d in want)
    raise ValueError(f"unknown claim query {q!r}")


def _group(model: Model, muscle: str) -> str:
    """Table 2's group of a muscle (its joints), from the DoFs it spans: 'Hip', 'Knee', 'Hip-Knee'..."""
    j = [x for x in ("Hip", "Knee", "Ankle", "Shoulder", "Elbow", "Wrist")
         if any(directions.joint_of(d)[0] == x for d in fig7.span(model, model.muscles[muscle]))]
    return "-".join(j)


# ---- verdicts -------------------------------------------------------------------------------------

def _names(xs) -> list[str]:
    return list(dict.fromkeys(xs))


def verdict(c: dict, value) -> str:
    kind, paper = c["kind"], c["paper"]
    if value is None:  # the analysis it needs was not run (e.g. `--only` left Fig. 9 out)
        return "not_checked"
    if kind == "number":
        tol = c.get("tol", 0.05)
        d = abs(value - paper)
        return "reproduced" if d <= tol * abs(paper) else "partly" if d <= max(5 * tol, 0.1) * abs(paper) else "not_reproduced"
    if kind == "range":
        lo, hi = value
        if abs(lo - paper[0]) <= 0.5 and abs(hi - paper[1]) <= 0.5:
            return "reproduced"
        if (abs(lo + paper[1]) <= 0.5 and abs(hi + paper[0]) <= 0.5) or abs(lo - paper[0]) <= 0.5 or abs(hi - paper[1]) <= 0.5:
            return "partly"
        return "not_reproduced"
    if kind == "fraction":
        return "reproduced" if value >= 0.95 * paper else "partly" if value >= 0.5 * paper else "not_reproduced"
    if kind == "agreement":
        return "reproduced" if value <= paper else "partly" if value <= 3 * paper else "not_reproduced"
    if kind == "top":
        want = _names(paper)
        got = _names(value)[:len(want)]
        if set(got) == set(want) and (not c.get("ordered") or got == want):
            return "reproduced"
        return "partly" if len(set(got) & set(want)) >= len(want) / 2 else "not_reproduced"
    if kind == "first":
        got = _names(value)
        return "reproduced" if got[:1] == [paper] else "partly" if paper in got[:3] else "not_reproduced"
    if kind == "set":
        a, b = set(value), set(paper)
        if a == b:
            return "reproduced"
        return "partly" if a | b and len(a & b) / len(a | b) >= 0.5 else "not_reproduced"
    raise ValueError(kind)


def _shown(value):
    if isinstance(value, list):
        return value[:8]
    if isinstance(value, float):
        return round(value, 6)
    return value


# ---- the ledger -----------------------------------------------------------------------------------

def ledger(model: Model, validation: dict | None = None, fig9_full: list | None = None, n: int = 49,
           variants=VARIANTS, progress=None, claims_file: Path = CLAIMS, fig9_n: int = FIG9_N) -> dict:
    """Every claim of claims_file with the model's value and verdict under each variant (n poses per
    Fig. 7 sweep, fig9_n Sobol base samples for the parameter indices)."""
    claims = yaml.safe_load(Path(claims_file).read_text())["claims"]
    labels = directions.derive(model)
    models = {"default": model, "table2": with_table2(model), "modenese": with_modenese(model),
              "posture": with_posture(model)}
    facts = {}
    for k, v in enumerate(variants):
        if models.get(v) is None:
            continue
        facts[v] = Facts(models[v], analyse_variant(models[v], n=n, fig9_n=fig9_n), validation,
                         fig9_full if v == "default" else None)
        if progress:
            progress(k + 1, len(variants), v)
    ch = charles_evidence(model)
    entries = []
    for c in claims:
        row = {"id": c["id"], "where": c["where"], "words": c["words"], "kind": c["kind"], "paper": c["paper"],
               "query": c["query"], "variants": {}}
        for v, f in facts.items():
            value, detail = query(c["query"], f, labels)
            row["variants"][v] = {"value": _shown(value), "detail": detail, "verdict": verdict(c, value)}
        row["model"] = row["variants"]["default"]["value"]
        row["detail"] = row["variants"]["default"]["detail"]
        row["verdict"] = row["variants"]["default"]["verdict"]
        if c["query"].startswith("arm:") and ch:
            value = ch["ranked"].get(c["query"][4:])
            named = set(c["paper"] if isinstance(c["paper"], list) else [c["paper"]])
            # his curves are each muscle's main DoF only: evidence only if they cover every muscle named
            if value is not None and named <= ch["covered"].get(c["query"][4:], set()):
                row["variants"]["charles"] = {"value": value[:8], "detail": "Charles's model, OpenSim, his pose (main DoF of each muscle)",
                                              "verdict": verdict(c, value)}
        flip = flipped(c, facts["default"], labels)
        if flip is not None:
            row["variants"]["opposite"] = flip
        if row["verdict"] not in ("reproduced", "not_checked"):
            row["cause"] = cause(c, row, model, labels)
        entries.append(row)
    counts = {k: sum(e["verdict"] == k for e in entries) for k in RANK}
    by_variant = {v: {k: sum(e["variants"].get(v, {}).get("verdict") == k for e in entries) for k in RANK}
                  for v in list(facts) + (["charles"] if ch else [])}
    causes = {}
    for e in entries:
        if "cause" in e:
            causes[e["cause"]["input"]] = causes.get(e["cause"]["input"], 0) + 1
    return {"claims": entries, "counts": counts, "by_variant": by_variant, "causes": causes,
            "investigations": investigations(model, facts, labels),
            "rules": __doc__.split("Verdict rules")[1].split("Causes:")[0].strip(),
            "convention": directions.CONVENTION,
            "variants": {"default": "the build", "table2": "Table 2's F_max, l_opt, l_slack, pennation as printed",
                         "modenese": "hindlimb l_opt, l_slack by Appendix B (Modenese) least squares",
                         "posture": "hindlimb at Charles et al.'s default pose",
                         "charles": "Charles et al.'s own model in OpenSim (hindlimb moment arms)"}}


def charles_evidence(model: Model) -> dict:
    """{'ranked': function -> hindlimb muscles ranked by Charles's own maximum moment arm in that
    function, 'covered': function -> the muscles his curves cover there} (his
    model in OpenSim over his sweep of each muscle's main DoF, as the hindlimb stage computed it).
    His coordinate's sign is carried onto this model's DoF by the sign of the two curves' overlap."""
    labels = directions.derive(model)
    kin = Kinematics(model)
    cols: dict[str, dict[str, float]] = {}
    rest = model.pose_vector(model.poses.get("rest", {}))
    for key, c in (model.reports.hindlimb or {}).get("fig6_all", {}).items():
        name, dof = key.split("/")
        ours = "R" + dof[:-2] if dof.endswith("_r") else None
        if ours not in labels or f"R_{name}" not in model.muscles:
            continue
        ch, mo = np.asarray(c["charles_m"]), np.asarray(c["model_m"])
        # model_m is dl/dq of this model's path per HIS coordinate (at his poses, mapped); this
        # model's dl/dq per its own DoF at rest gives the sign of dq_ours/dq_his
        mine = MusclePaths(kin, [model.muscles[f"R_{name}"]]).lengths_and_derivatives(rest[None])[1][0, 0, kin.dof_names.index(ours)]
        if mine == 0 or np.mean(mo) == 0:
            continue
        arm = -ch * np.sign(np.mean(mo)) * np.sign(mine)
        for sign, func in ((1.0, labels[ours]["plus"]), (-1.0, labels[ours]["minus"])):
            v = float(max((sign * arm).max(), 0.0))
            col = cols.setdefault(func, {})
            col[short(f"R_{name}")] = max(col.get(short(f"R_{name}"), 0.0), v)
    ranked, covered = {}, {}
    for func, col in cols.items():
        top = max(col.values(), default=0.0)
        ranked[func] = [m for m, v in sorted(col.items(), key=lambda x: -x[1]) if v >= ACTS * top and v > 0]
        covered[func] = set(col)
    return {"ranked": ranked, "covered": covered} if ranked else {}


def investigations(model: Model, facts: dict, labels: dict) -> dict:
    """What is mbuild's and what is the paper's, each finding computed here."""
    out = {}
    h = (model.reports.hindlimb or {})
    th = h.get("thigh_length_m", {})
    fits = {v["muscle"]: v for v in h.get("via_points", [])}
    for name in ("RF", "OI"):
        c = h.get("fig6_all", {}).get(f"{name}/Hip_flexion_r")
        if c is None or not th:
            continue
        ch = np.abs(np.asarray(c["charles_m"])).max() / th["reference"]
        mo = np.abs(np.asarray(c["model_m"])).max() / th["model"]
        fit = fits.get(f"R_{name}", {})
        out[f"{name} hip moment arm"] = {
            "charles_peak_thigh": ch, "model_peak_thigh": mo, "ratio": mo / ch,
            "finding": f"at Charles's poses this model's via-point path peaks at {mo:.3f} thigh lengths against Charles's "
                       f"wrapped {ch:.3f} ({100 * mo / ch:.0f} %); the via-point fit's RMS error over its DoFs is "
                       f"{fit.get('rms_after_m', float('nan')) * 1e3:.3f} mm with {fit.get('via_points', '?')} via points "
                       f"(target {fit.get('target_rms_m', float('nan')) * 1e3:.3f} mm): mbuild's path, not the parameters "
                       f"(Table 2's variant leaves moment arms unchanged)"}
    d = facts.get("default")
    p = facts.get("posture")
    for name in ("AB", "QF"):
        if d is None:
            continue
        both = lambda f: name in f.acting("hip flexion") and name in f.acting("hip extension")  # noqa: E731
        arm = {k: (f.cols.get("hip flexion", {}).get(name, {}).get("arm", 0.0),
                   f.cols.get("hip extension", {}).get(name, {}).get("arm", 0.0)) for k, f in (("rest", d), ("charles pose", p)) if f}
        out[f"Fig. 11 {name}"] = {
            "finding": f"{name}'s largest hip flexion / extension moment arms over the sweep: "
                       + "; ".join(f"{k} {a[0] * 1e3:.3f} / {a[1] * 1e3:.3f} mm" for k, a in arm.items())
                       + f"; a zero crossing at rest: {both(d)}" + (f", at Charles's pose: {both(p)}" if p else "")}
    t2 = facts.get("table2")
    if d is not None:
        rng = {r["muscle"][2:]: (r["min_norm_fibre_length"], r["max_norm_fibre_length"]) for r in d.a["fig8"] if r["muscle"].startswith("R_")}
        rng2 = {r["muscle"][2:]: (r["min_norm_fibre_length"], r["max_norm_fibre_length"]) for r in t2.a["fig8"]
                if r["muscle"].startswith("R_")} if t2 else {}
        names = ("BBS", "BRA", "ECRB", "ECRL", "EIP1", "EIP2", "EDL", "PT")
        out["Fig. 8 lists"] = {"finding": "normalised fibre ranges (default | Table 2's parameters): " + "; ".join(
            f"{n} {rng[n][0]:.2f}-{rng[n][1]:.2f}" + (f" | {rng2[n][0]:.2f}-{rng2[n][1]:.2f}" if n in rng2 else "")
            for n in names if n in rng) + ". Of the paper's forelimb active-only muscles, active only here: default "
            + (", ".join(n for n in names[:6] if n in rng and rng[n][1] <= 1.0) or "none") + "; with Table 2's parameters "
            + (", ".join(n for n in names[:6] if n in rng2 and rng2[n][1] <= 1.0) or "none")
            + ": what Table 2's parameters fix is mbuild's Appendix C l_slack; what remains is the paths'"}
        lead = {}
        for k, f in facts.items():
            cnt = {}
            for r in f.a["fig9"]:
                w = max(("f_max", "l_opt", "l_slack"), key=lambda q: r[q])
                cnt[w] = cnt.get(w, 0) + 1
            lead[k] = cnt
        out["Fig. 9 dominance"] = {"finding": "most influential parameter over the muscle-DoF pairs, per variant: " + "; ".join(
            f"{k} {v}" for k, v in lead.items()) + ". F_max's index is high only where the moment is nearly linear in "
            "F_max (the active plateau); muscles on the passive curve or the ascending limb are l_opt/l_slack-dominated"}
    sol = model.muscles.get("R_SOL")
    if sol is not None:
        out["SOL F_max"] = {"finding": f"Table 2 prints {table2_rows()['SOL'][0]} N; the model reads {sol.f_max:.3f} N from "
                                       "Charles et al.'s .osim, the source the note says Table 2 copies: the paper is wrong"}
    return out


def flipped(c: dict, f: Facts, labels: dict) -> dict | None:
    """The claim read with the DoF's opposite direction (a label convention's evidence): only for
    the claims on a Fig. 7 column."""
    kind, _, arg = c["query"].partition(":")
    if kind not in ("arm", "moment", "acting", "single"):
        return None
    other = _opposite(labels, arg)
    if other is None:
        return None
    value, detail = query(f"{kind}:{other}", f, labels)
    return {"value": _shown(value), "detail": f"read as {other}: {detail}", "verdict": verdict(c, value)}


def cause(c: dict, row: dict, model: Model, labels: dict) -> dict:
    """Which input accounts for a claim the default build does not reproduce, with the evidence."""
    v = row["variants"]
    base = RANK[row["verdict"]]
    q = c["query"]
    # specific evidence first: each computed here
    if q == "f_max:SOL":
        t2 = table2_rows()["SOL"]
        return {"input": "paper", "why": f"Table 2 prints SOL F_max {t2[0]} N; Charles et al.'s model, which the note says "
                                          f"it copies, has {model.muscles['R_SOL'].f_max:.3f} N (read from his .osim): a typing error"}
    if q == "count:forelimb_muscles":
        return {"input": "paper", "why": "Table 2 lists 17 forelimb muscles, the released muscle file 18: pronator "
                                          "quadratus (PQU), which the paper's own §III-C (Fig. 8) discusses"}
    if q.startswith("range:"):
        lab = labels[q.split(":")[1]]
        return {"input": "paper", "why": f"Table 1 and the released skeleton differ; the model keeps the skeleton's range "
                                          f"{row['model']} deg (+q = {lab['plus']}); Table 1 prints {c['paper']}"
                                          + (" (the same span mirrored: a sign convention)" if row["verdict"] == "partly" else "")}
    if "ankle adduction" in q or "ankle abduction" in q:
        lab = labels.get("RAnkle_adduction", {})
        return {"input": "paths", "why": f"the skeleton's ankle adduction DoF rotates about its inversion axis: {lab.get('note', '')}"}
    if q == "acting:elbow pronation":
        return {"input": "paper", "why": f"the paper's own forelimb (Table 2: PTE, pronator teres; Fig. 8: pronator quadratus) "
                                          f"has pronators; the model's: {row['model']}"}
    if q.startswith("table2_match:forelimb:l_slack"):
        return {"input": "parameters", "why": "mbuild solves Appendix C's problem exactly (stages/slack.py); the problem is not "
                                               "identifiable (an interval of l_slack fits), so Table 2's values are one arbitrary point of it; " + row["detail"]}
    if q.startswith("table2_match:hindlimb:l_") or q.startswith("table2_match:hindlimb:f_max"):
        return {"input": "parameters", "why": "the model's hindlimb values come from Charles et al.'s .osim and this model's "
                                               "scaling (recipe: l_mt ratio); " + row["detail"]}
    for name, what in (("table2", "parameters"), ("modenese", "parameter scaling"), ("posture", "posture"),
                       ("charles", "paths")):
        if name in v and RANK[v[name]["verdict"]] > base:
            return {"input": what, "why": f"{v[name]['verdict']} with {name}: {v[name]['detail']} (default: {row['detail']})"}
    if "opposite" in v and RANK[v["opposite"]["verdict"]] > base:
        dof = next(d for d, lab in labels.items() if c["query"].split(":")[1] in (lab["plus"], lab["minus"]))
        return {"input": "paper (direction label)", "why": f"{v['opposite']['verdict']} when read in the opposite direction "
                                                           f"({v['opposite']['detail']}): the paper's label for this direction of "
                                                           f"{dof[1:]} is the opposite of the bones' ({labels[dof]['measure']})"}
    if "charles" in v and RANK[v["charles"]["verdict"]] <= base:
        return {"input": "paper", "why": f"Charles's own model does not reproduce it either ({v['charles']['verdict']}: "
                                          f"{', '.join(v['charles']['value'][:5])}); default: {row['detail']}"}
    # by elimination: neither parameter set nor Charles's posture changes the verdict, so what is left
    # is the path geometry (a moment arm does not depend on the parameters at all)
    tried = [k for k in ("table2", "modenese", "posture") if k in v]
    if tried and all(RANK[v[k]["verdict"]] <= base for k in tried):
        kind = q.split(":")[0]
        fore = any(j in q for j in ("shoulder", "elbow", "wrist", "forelimb"))
        if kind in ("arm", "acting", "single", "both", "crossing", "fig6", "moment", "fig8", "fig9"):
            where = ("the forelimb paths as the paper released them (farms-mouse attachments, unchanged by mbuild)"
                     if fore else "mbuild's hindlimb via-point paths (fitted to Charles's wrapped ones)")
            return {"input": "paths (by elimination)" if not fore else "paper's released paths (by elimination)",
                    "why": f"{', '.join(tried)} leave it {', '.join(v[k]['verdict'] for k in tried)}: not the parameters "
                           f"or the posture; what remains is {where}; default: {row['detail']}"}
    return {"input": "unexplained", "why": f"no variant reproduces it; default: {row['detail']}"}


def make(model: Model, folder: Path, validation: dict | None = None, progress=None, n: int = 49) -> dict:
    """analysis/claims.json (folder = DIR/analysis)."""
    folder = Path(folder)
    fig9_full = None
    if (folder / "fig9.csv").is_file():
        import csv

        with open(folder / "fig9.csv") as fh:
            fig9_full = list(csv.DictReader(fh))
    out = ledger(model, validation, fig9_full, n=n, progress=progress)
    write_text(folder / "claims.json", json.dumps(out, indent=1, default=_json) + "\n")
    return out


def _json(x):
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(type(x))
