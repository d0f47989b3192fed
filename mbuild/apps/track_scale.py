"""Subject scaling from the keypoints, as OpenSim's Scale tool does: per body group, the ratio of
the distances between keypoints in the data to the distances between the same markers on the model
(the map's anatomical placements, before the offset fit adapts them), over the frames where both
keypoints are seen (not interpolated), each chain's keypoint polyline by its median length over
those frames against the model's zero pose. The factors go into a subject recipe that `extends`
the built one."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml

from mbuild.inputs import recipe as recipe_mod
from mbuild.engines.mujoco_markers import MarkerModel

# group -> keypoint chains measured in the data and on the model. Only keypoints near a joint
# centre or a bony point that the map can place with some confidence: the ears (pinna tips), the
# dorsal skin points (Neck, Spine, Trunk) and the distal leg points (whose labels sit closer
# together in the data than the model's bones can place them: Knee to Heel 12 mm against a 24 mm
# tibia) would measure the map's guesses, not the animal. Head and spine share the body's length,
# nose to tail base (the chord, the model straight as the animal walking).
PAIRS = {
    "head": [["Nose", "TTI"]],
    "spine": [["Nose", "TTI"]],
    "tail": [["TTI", "Tail_0", "Tail_1", "Tail_2", "Tail_3", "Tail_4", "TailTip"]],
    "pelvis": [["Hip_L", "Hip_R"]],
    "hindlimb": [["Hip_L", "Knee_L"], ["Hip_R", "Knee_R"]],
    "forelimb": [["Shoulder_L", "Elbow_L"], ["Shoulder_R", "Elbow_R"]],
}


def _length(P: np.ndarray) -> np.ndarray:
    """Polyline length of points (..., n, 3)."""
    return np.linalg.norm(np.diff(P, axis=-2), axis=-1).sum(-1)


def factors(mm: MarkerModel, initial_offsets: np.ndarray, names: list[str], Y: np.ndarray, W: np.ndarray) -> dict:
    """{group: {factor, data_mm, model_mm, frames, chains}} from world keypoints Y (frames x K x 3, m)."""
    saved = mm.offsets
    mm.offsets = initial_offsets
    zero = mm.set_root(np.array(mm.m.qpos0), np.eye(3), np.zeros(3))
    P0 = mm.forward(zero)
    mm.offsets = saved
    out = {}
    for group, chains in PAIRS.items():
        data, model, frames = [], [], []
        for chain in chains:
            if any(n not in names for n in chain):
                continue
            idx = [names.index(n) for n in chain]
            seen = (W[:, idx] >= 1.0).all(1)
            if seen.sum() < 10:
                continue
            L = _length(Y[seen][:, idx]) * 1e3
            data.append(np.median(L))
            model.append(_length(P0[idx]) * 1e3)
            frames.append(int(seen.sum()))
        if data:
            out[group] = {"factor": float(np.sum(data) / np.sum(model)), "data_mm": float(np.sum(data)),
                          "model_mm": float(np.sum(model)), "frames": min(frames),
                          "chains": [c for c in chains if all(n in names for n in c)]}
    return out


def subject_recipe(base_recipe: Path, out_dir: Path, scales: dict, mm: MarkerModel, name: str | None = None) -> tuple[str, dict]:
    """The subject recipe's text (extends `base_recipe`) and what it predicts: the scaled model's
    mass (each body's mass by its factor cubed: mass follows the volume) and thigh length."""
    base = recipe_mod.read(base_recipe)
    groups = {g: round(v["factor"], 4) for g, v in scales.items()}
    group_of = {b["name"]: b["group"] for b in base["bodies"]}
    m = mm.m
    mass0 = float(m.body_mass.sum())
    mass1 = float(sum(m.body_mass[i] * groups.get(group_of.get(m.body(i).name, ""), 1.0) ** 3
                      for i in range(m.nbody)))
    inertia = dict(base["inertia"])
    if inertia.get("target_mass"):
        inertia["target_mass"] = round(float(inertia["target_mass"]) * mass1 / mass0, 8)
    thigh0 = float(np.linalg.norm(m.body_pos[m.body("RTibia").id])) if "RTibia" in group_of else float("nan")
    thigh1 = thigh0 * groups.get("hindlimb", 1.0)
    rel = os.path.relpath(Path(base_recipe).resolve(), Path(out_dir).resolve())
    lines = [
        f"# Subject recipe written by `mbuild track`: {base['name']} scaled per body group to the tracked",
        "# animal (factors = keypoint distances in the data / the same markers' on the model; see",
        "# track.json `scale`). Build it with `mbuild build` (from this folder's parent or anywhere).",
        f"# Predicted: mass {mass1 * 1e3:.2f} g (model {mass0 * 1e3:.2f} g), thigh (hip to knee) "
        f"{thigh1 * 1e3:.1f} mm (model {thigh0 * 1e3:.1f} mm).",
        "schema: mbuild-recipe/1",
        f"extends: {rel}",
        f"name: {name or base['name'] + '-subject'}",
        f"description: {base['name']} scaled to a tracked animal by mbuild track.",
        "validate:",
        "  paper: false  # the paper's counts, mass and lengths are the paper's animal's, not this one's",
        "scale:",
        "  source: mbuild track (keypoint distances)",
        "  groups:",
        *[f"    {g}: {v}" for g, v in sorted(groups.items())],
        "# the base recipe's inertia, its target mass scaled as the bodies' volumes are",
        yaml.safe_dump({"inertia": inertia}, sort_keys=False).rstrip(),
    ]
    return "\n".join(lines) + "\n", {"mass_g": mass1 * 1e3, "model_mass_g": mass0 * 1e3,
                                     "thigh_mm": thigh1 * 1e3, "model_thigh_mm": thigh0 * 1e3, "groups": groups}
