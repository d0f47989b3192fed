"""`mbuild analyse all`: every analysis of a built model, one step after the other, each figure into
DIR/analysis/, the pictures into DIR/report/, and DIR/report/index.html refreshed last.

A step is (name, function(ctx) -> one line saying what it wrote). The paper's Figs 7 to 11 are
modules `mbuild.analysis.fig7` ... with `make(model, folder, progress) -> dict` writing
folder/figN.png (and .csv); the page lists a figure not made (e.g. `--only` left it out)."""

from __future__ import annotations

import importlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from mbuild.core.files import write_text
from mbuild.core.errors import MbuildError
from mbuild.analysis import moment_arms as ma
from mbuild.analysis import registration as reg
from mbuild.apps import render
from mbuild.apps.simulate import run
from mbuild.core.figures import write_csv
from mbuild.inputs import recipe as recipe_mod
from mbuild.stages import pipeline
from mbuild.report import page as html
from mbuild.validate import folder as folder_check


@dataclass
class Context:
    recipe: Path
    folder: Path  # the built model's folder, DIR
    data: str | None
    model: object
    seconds: float = 1.0  # simulated time of the MuJoCo drop
    log: object = print

    @property
    def analysis(self) -> Path:
        return self.folder / "analysis"

    @property
    def report(self) -> Path:
        return self.folder / "report"


def _every(k: int):
    return lambda log: (lambda i, n, what: log(f"  {i}/{n} {what}") if i % k == 0 or i == n else None)


def moment_arms(ctx: Context) -> str:
    rows = ma.compute(ctx.model, 25)
    # the table only: a plot per muscle costs one to two seconds (minutes for all), and Figs 7 and 11
    # show the moment arms; `mbuild analyse moment-arms` draws them
    write_csv(rows, ctx.analysis / "moment_arms" / "moment_arms.csv", digits=9)
    return f"analysis/moment_arms/moment_arms.csv ({len(rows)} rows)"


def paper_figure(n: int):
    def step(ctx: Context) -> str:
        mod = importlib.import_module(f"mbuild.analysis.fig{n}")
        out = {k: v for k, v in (mod.make(ctx.model, ctx.analysis, progress=_every(25)(ctx.log)) or {}).items()
               if k not in ("figure", "csv")}  # the figure's numbers, for the page; not where it was written
        write_text(ctx.analysis / f"fig{n}.json", json.dumps(out, indent=1, default=str) + "\n")
        facts = [f"{k} {v}" for k, v in out.items() if _short(v)]
        return f"analysis/fig{n}.png" + (f" ({', '.join(facts)})" if facts else "")
    step.__name__ = f"fig{n}"
    return step


def _short(v) -> bool:
    return isinstance(v, (int, float, str)) and len(str(v)) < 40


def simulate(ctx: Context) -> str:
    res = run(ctx.folder, "mujoco", ctx.seconds, None, log=lambda s: None)
    write_text(ctx.analysis / "simulate_mujoco.json", json.dumps(res.as_dict(), indent=1) + "\n")
    return (f"analysis/simulate_mujoco.json: {ctx.seconds:g} s drop, {'stable' if res.stable else 'UNSTABLE'}, "
            f"{res.contacts} contacts at the end")


def renders(ctx: Context) -> str:
    files = render.render(ctx.folder, ctx.report, *render.groups_of(ctx.model))
    return f"report/: {', '.join(p.name for p in files)}"


def registration(ctx: Context) -> str:
    out = reg.sheet(ctx.recipe, ctx.report / "registration.png", ctx.data)
    if not out:
        return "skipped: the recipe registers no bones (no hindlimb section)"
    return "report/registration.png: " + ", ".join(f"{b} {v['surface_median_mm']:.2f} mm" for b, v in out.items())


def page(ctx: Context) -> str:
    path, missing = html.write(ctx.folder)
    broken = html.problems(path)
    if broken:  # the page is written from what exists: a reference to nothing is a bug here
        raise RuntimeError(f"{path}: {'; '.join(broken)}")
    return "report/index.html" + (f"; not made yet: {', '.join(missing)}" if missing else "")


STEPS = [("moment-arms", moment_arms), *((f"fig{n}", paper_figure(n)) for n in (7, 8, 9, 10, 11)),
         ("simulate", simulate), ("renders", renders), ("registration", registration), ("report", page)]


def check_built(folder: Path, recipe: str) -> None:
    """MbuildError unless `folder` holds a model built by `mbuild build` (stamp and report)."""
    folder_check.read_stamp(folder, recipe)
    if not (folder / "report" / "validation.json").is_file():
        raise MbuildError(f"no report/validation.json: not a built model's folder; rebuild it: "
                          f"mbuild build {recipe} --out {folder} --force", file=folder / "report" / "validation.json")


def run(recipe: Path, folder: Path | None = None, data: str | None = None, log=print,
        steps=None) -> dict[str, tuple[str, float]]:
    """Run the steps (default all); returns step -> (result line, seconds)."""
    # before anything imports mujoco: it picks its OpenGL platform once, at import
    os.environ.setdefault("MUJOCO_GL", "egl")
    recipe = Path(recipe)
    if folder is not None:
        check_built(Path(folder), str(recipe))  # before the recipe's stages run
    log(f"loading {recipe} (the stages' cache makes this quick unless the code or data changed)")
    model, _, _ = pipeline.load(recipe, data, log=log)
    folder = Path(folder) if folder is not None else Path("build") / model.name
    check_built(folder, str(recipe))
    if not model.muscles:
        raise MbuildError("the recipe has no muscles: there is nothing to analyse", file=str(recipe), key="muscles")
    ctx = Context(recipe, folder, data, model, log=log)
    chosen = [s for s in STEPS if steps is None or s[0] in steps]
    times = {}
    for i, (name, fn) in enumerate(chosen):
        log(f"[{i + 1}/{len(chosen)}] {name} ...")
        t0 = time.perf_counter()
        line = fn(ctx)
        dt = time.perf_counter() - t0
        times[name] = (line, dt)
        log(f"[{i + 1}/{len(chosen)}] {name}: {line} ({dt:.1f} s)")
    return times
