"""Regenerate the README's pictures of the model and its Fig. 7 from the built model, so that what
the README shows is what `mbuild analyse all` made, never pasted by hand.

    .venv/bin/python examples/report_figures.py [--build build/mouse] [--readme docs/report.md] [--images docs/img]

Copies the renders and analysis/fig7.png of the built folder into docs/img/ and rewrites the block
between the README's `<!-- renders:begin -->` and `<!-- renders:end -->` markers. Run
`make analysis` (`mbuild analyse all recipes/mouse.yaml`) first."""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- renders:begin -->", "<!-- renders:end -->"
# (file in the built folder, name in docs/img, alt text)
PICTURES = [("report/render_lateral.png", "render_lateral.png", "the mouse at its rest pose, from the right"),
            ("report/render_dorsal.png", "render_dorsal.png", "from above"),
            ("report/render_right_hindlimb.png", "render_right_hindlimb.png", "right hindlimb"),
            ("report/render_right_forelimb.png", "render_right_forelimb.png", "right forelimb")]
FIG7 = ("analysis/fig7.png", "fig7.png", "Fig. 7: maximum moment arm and moment per joint function")


def block(build: Path, images: Path, have_fig7: bool, page: Path = REPO / "docs" / "report.md") -> str:
    rel = Path(os.path.relpath(images, Path(page).resolve().parent)).as_posix()  # links from the page's folder
    where = build.relative_to(REPO).as_posix() if build.is_relative_to(REPO) else build.as_posix()
    lines = [BEGIN, "", f"Produced by `examples/report_figures.py` from `{where}/report/` and `{where}/analysis/` "
             "after `make analysis` (do not edit by hand). Rendered by MuJoCo offscreen (EGL) from the MJCF at its "
             "`rest` keyframe; muscle paths blue for the hindlimb, orange for the forelimb. The same pictures, the "
             f"registration sheet and every figure are in `{where}/report/index.html`.", ""]
    lines += [" ".join(f'<img src="{rel}/{name}" alt="{alt}" width="49%">' for _, name, alt in PICTURES[:2]), ""]
    lines += [" ".join(f'<img src="{rel}/{name}" alt="{alt}" width="49%">' for _, name, alt in PICTURES[2:]), ""]
    if have_fig7:
        lines += [f"![{FIG7[2]}]({rel}/{FIG7[1]})", ""]
        summary = build / "analysis" / "fig7.csv"
        if summary.is_file():
            n = sum(1 for _ in summary.open()) - 1
            lines += [f"Fig. 7's {n} cells (muscle × joint function) are in `analysis/fig7.csv`.", ""]
    lines.append(END)
    return "\n".join(lines)


def replace(text: str, block_text: str) -> str:
    if BEGIN in text and END in text:
        return re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: block_text, text, flags=re.S)
    return text.rstrip("\n") + "\n\n" + block_text + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=str(REPO / "build" / "mouse"))
    ap.add_argument("--readme", default=str(REPO / "docs" / "report.md"), help="the page holding the block")
    ap.add_argument("--images", default=str(REPO / "docs" / "img"))
    args = ap.parse_args()
    build, images = Path(args.build).resolve(), Path(args.images).resolve()
    missing = [src for src, _, _ in PICTURES if not (build / src).is_file()]
    if missing:
        sys.exit(f"error: {build}: {', '.join(missing)} not made; run `make analysis` "
                 f"(mbuild analyse all recipes/mouse.yaml) first")
    have_fig7 = (build / FIG7[0]).is_file()
    if not have_fig7:
        print(f"warning: {build / FIG7[0]} not made; the README block leaves Fig. 7 out", file=sys.stderr)
    images.mkdir(parents=True, exist_ok=True)
    for src, name, _ in PICTURES + ([FIG7] if have_fig7 else []):
        (images / name).write_bytes((build / src).read_bytes())
    readme = Path(args.readme)
    text = block(build, images, have_fig7, Path(args.readme))
    readme.write_text(replace(readme.read_text(), text))
    print(text)


if __name__ == "__main__":
    main()
