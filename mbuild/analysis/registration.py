"""The registration sheet: per registered hindlimb bone, Charles et al.'s bone points carried by the
registration (`stages/register.py`, the transform the build used) over this model's bone, in two
projections onto the model bone's principal axes, with the landmark pairs marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from mbuild.inputs import osim_read
from mbuild.stages import register
from mbuild.core.figures import pyplot, write_png
from mbuild.inputs import recipe as recipe_mod


def registrations(recipe: Path, data: str | None = None) -> tuple[dict, object, object, dict]:
    """(bone -> Registration, model, manifest, landmark config): the registration the build runs,
    with the recipe's own steps (ICP, thin-plate-spline warp), recomputed here because the warp is a
    function, not a cacheable matrix (about 10 s)."""
    model, doc, manifest, _ = recipe_mod.prepare(Path(recipe), data)  # before any stage welds a DoF
    settings = doc.get("hindlimb")
    if not settings:
        return {}, model, manifest, {}
    cfg = yaml.safe_load(register.LANDMARKS.read_text())
    charles = osim_read.read(manifest.resolve(settings["reference"]), warn=lambda s: None)
    regs = register.register(model, charles, manifest, cfg, refine=settings.get("refine") == "icp",
                             warp=settings.get("warp") == "thin_plate_spline")
    return regs, model, manifest, cfg


def bone_points(model, manifest, cfg: dict, reg) -> tuple[np.ndarray, np.ndarray]:
    """(Charles's points, the registration's target surface) of one bone, in the registration's
    frame: the target is what the fit saw (the right hemipelvis without the sacrum, for the pelvis)."""
    c = cfg["bones"][reg.bone]["charles"]
    P = np.loadtxt(manifest.resolve(c["points"])) * manifest.get(c["points"]).scale
    return P, np.asarray(reg.surface.mesh.vertices)


def sheet(recipe: Path, path: Path, data: str | None = None) -> dict:
    """Write the sheet to `path`; returns per bone the numbers its panels show (mm)."""
    regs, model, manifest, cfg = registrations(recipe, data)
    if not regs:
        return {}
    plt = pyplot()
    fig, axes = plt.subplots(len(regs), 2, figsize=(11, 2.2 * len(regs) + 0.8), squeeze=False)
    out = {}
    for row, (bone, reg) in enumerate(regs.items()):
        P, V = bone_points(model, manifest, cfg, reg)
        X = reg.apply(P)
        centre = V.mean(0)
        _, _, Vt = np.linalg.svd(V - centre, full_matrices=False)  # principal axes of this model's bone
        lm_c = reg.apply(np.array([a for a, _ in reg.landmarks.values()]))
        lm_m = np.array([b for _, b in reg.landmarks.values()])
        for col, (i, j) in enumerate(((0, 1), (0, 2))):
            ax = axes[row, col]
            pv, px = (V - centre) @ Vt.T * 1e3, (X - centre) @ Vt.T * 1e3
            ax.scatter(pv[::3, i], pv[::3, j], s=0.4, color="0.6", label="this model's bone", rasterized=True)
            ax.scatter(px[:, i], px[:, j], s=0.8, color="C0", alpha=0.6, label="Charles, registered", rasterized=True)
            a, b = (lm_c - centre) @ Vt.T * 1e3, (lm_m - centre) @ Vt.T * 1e3
            ax.scatter(b[:, i], b[:, j], marker="+", s=40, color="k", label="landmark (this model)")
            ax.scatter(a[:, i], a[:, j], marker="x", s=30, color="C3", label="landmark (Charles, registered)")
            ax.set_aspect("equal")
            ax.set_xlabel(f"principal axis {i + 1} (mm)", fontsize=8)
            ax.set_ylabel(f"principal axis {j + 1} (mm)", fontsize=8)
            ax.tick_params(labelsize=7)
        sd = reg.surface_distance
        axes[row, 0].set_title(f"{bone}: Charles {reg.charles_body} onto {reg.frame_body} ({reg.method}); landmark RMS "
                               f"{reg.rms_residual * 1e3:.2f} mm, surface distance median {sd['median_m'] * 1e3:.2f} / "
                               f"p95 {sd['p95_m'] * 1e3:.2f} mm", fontsize=8, loc="left")
        out[bone] = {"landmark_rms_mm": reg.rms_residual * 1e3, "surface_median_mm": sd["median_m"] * 1e3,
                     "surface_p95_mm": sd["p95_m"] * 1e3, "charles_points": int(len(P))}
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="", marker="o", ms=4, color="0.6", label="this model's bone (vertices)"),
               Line2D([], [], ls="", marker="o", ms=4, color="C0", label="Charles's bone points, registered"),
               Line2D([], [], ls="", marker="+", ms=7, color="k", label="landmark (this model)"),
               Line2D([], [], ls="", marker="x", ms=6, color="C3", label="landmark (Charles, registered)")]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("Registration of Charles et al.'s hindlimb bones onto this model's (zero pose, in the bone's frame)",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    write_png(fig, Path(path), dpi=100)
    return out
