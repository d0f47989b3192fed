"""Paper Fig. 8 as `analyse all` makes it: fig8.png and fig8.csv, the operating range of each
muscle's normalised fibre length (mbuild.analysis.fibre_lengths)."""

from __future__ import annotations

from pathlib import Path

from mbuild.core.model import Model
from mbuild.analysis import fibre_lengths


def make(model: Model, folder: Path, progress=None) -> dict:
    rows = fibre_lengths.compute(model)
    fibre_lengths.write(rows, folder, stem="fig8")
    if progress:
        progress(1, 1, "fig8")
    regions: dict[str, int] = {}
    for r in rows:
        regions[r["region"]] = regions.get(r["region"], 0) + 1
    return {"figure": str(Path(folder) / "fig8.png"), "csv": str(Path(folder) / "fig8.csv"),
            "muscles": len(rows), "regions": dict(sorted(regions.items())),
            "active_only": sorted(r["muscle"] for r in rows if r["region"] == "active only" and r["muscle"].startswith("R_")),
            "passive_only": sorted(r["muscle"] for r in rows if r["region"] == "passive only" and r["muscle"].startswith("R_"))}
