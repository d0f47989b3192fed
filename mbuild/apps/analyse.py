"""`mbuild analyse all`: every analysis of a built model, one step after the other, each figure into
DIR/analysis/, the pictures into DIR/report/, and DIR/report/index.html refreshed last.

A step is (name, function(ctx) -> one line saying what it wrote). The paper's Figs 7 to 11 are
modules `mbuild.analysis.fig7` ... with `make(model, folder, progress) -> dict` writing
folder/figN.png (and .csv); the page lists a figure not made (e.g. `--only` left it out). `claims`
(after the figures: it reads fig9.csv) writes analysis/claims.json, the paper's claims beside the
model's values under the default build and the attribution variants (mbuild.analysis.claims)."""

from __future__ import annotations

import functools
import importlib
import json
import os
import sys
import time

# MuJoCo picks its OpenGL platform once, when first imported (the stages below import it): the
# renders and the drop's picture are offscreen, EGL
if "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")
from dataclasses import dataclass
from pathlib import Path

from mbuild.core import outfolder
from mbuild.core.files import write_bytes, write_text
from mbuild.core.stamp import recipe_digest
from mbuild.core.errors import MbuildError
from mbuild.analysis import claims as ledger
from mbuild.analysis import moment_arms as ma
from mbuild.analysis import registration as reg
from mbuild.apps import render
from mbuild.apps.simulate import check_trusted
from mbuild.apps.simulate import run as simulate_run  # this module defines its own run()
from mbuild.core.figures import write_csv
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
    quick: bool = False  # the quick path (QUICK_SOBOL_N; pictures skipped where MuJoCo cannot render)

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


# the quick path's Sobol N for Fig. 9, every pair at this N (sensitivity.N_BASE, where the full run
# starts): the widest 95 % interval is then about 0.3 instead of under 0.05 (fig9.json says it)
QUICK_SOBOL_N = 1024


def paper_figure(n: int):
    def step(ctx: Context) -> str:
        mod = importlib.import_module(f"mbuild.analysis.fig{n}")
        extra = {"n_base": QUICK_SOBOL_N} if ctx.quick and n == 9 else {}
        out = {k: v for k, v in (mod.make(ctx.model, ctx.analysis, progress=_every(25)(ctx.log), **extra) or {}).items()
               if k not in ("figure", "csv")}  # the figure's numbers, for the page; not where it was written
        write_text(ctx.analysis / f"fig{n}.json", json.dumps(out, indent=1, default=str) + "\n")
        facts = [f"{k} {v}" for k, v in out.items() if _short(v)]
        return f"analysis/fig{n}.png" + (f" ({', '.join(facts)})" if facts else "")
    step.__name__ = f"fig{n}"
    return step


def _short(v) -> bool:
    return isinstance(v, (int, float, str)) and len(str(v)) < 40


SIMULATION_FRAMES = 5  # the drop's picture: frames at 0, 1/4 ... 4/4 of the run


@functools.cache  # a second failed attempt can abort the process (libc++'s recursive static init)
def can_render() -> str | None:
    """None if MuJoCo can render offscreen here, else why not."""
    import mujoco

    try:
        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
        mujoco.Renderer(m, 8, 8).close()
    except Exception as e:  # noqa: BLE001 (any failure of the GL platform)
        return f"{type(e).__name__}: {e}"
    return None


def simulate(ctx: Context) -> str:
    import tempfile

    no_gl = can_render()
    with tempfile.TemporaryDirectory() as tmp:
        frames = None if no_gl else Path(tmp) / "frames"
        res = simulate_run(ctx.folder, "mujoco", ctx.seconds, None, log=lambda s: None, trust_edits=True,  # checked at the start
                  frames=frames, frame_every=ctx.seconds / (SIMULATION_FRAMES - 1) - 1e-9)
        res.extra.pop("frames", None)  # a temporary folder: not part of the result
        write_text(ctx.analysis / "simulate_mujoco.json", json.dumps(res.as_dict(), indent=1) + "\n")
        picture = ""
        if frames is not None:
            write_bytes(ctx.report / "simulation.png", _strip(sorted(frames.glob("frame_*.png"))[:SIMULATION_FRAMES]))
            picture = ", report/simulation.png"
        else:
            picture = f"; no picture (MuJoCo cannot render offscreen: {no_gl})"
    return (f"analysis/simulate_mujoco.json: {ctx.seconds:g} s drop, {'stable' if res.stable else 'UNSTABLE'}, "
            f"{res.contacts} contacts at the end{picture}")


def _strip(paths: list[Path]) -> bytes:
    """The frames side by side at half size, one PNG."""
    import io

    from PIL import Image

    imgs = [Image.open(p).convert("RGB") for p in paths]
    w, h = imgs[0].width // 2, imgs[0].height // 2
    out = Image.new("RGB", (w * len(imgs), h), "white")
    for k, im in enumerate(imgs):
        out.paste(im.resize((w, h), Image.LANCZOS), (k * w, 0))
    buf = io.BytesIO()
    out.save(buf, format="png", optimize=True)
    return buf.getvalue()


def renders(ctx: Context) -> str:
    if ctx.quick:
        why = can_render()
        if why:  # the quick path (`make`) needs no root: without Mesa's EGL the page says they are missing
            return f"skipped: MuJoCo cannot render offscreen ({why}); `make render-deps` installs Mesa's EGL"
    files = render.render(ctx.folder, ctx.report, *render.groups_of(ctx.model))
    return f"report/: {', '.join(p.name for p in files)}"


def registration(ctx: Context) -> str:
    out = reg.sheet(ctx.recipe, ctx.report / "registration.png", ctx.data)
    if not out:
        return "skipped: the recipe registers no bones (no hindlimb section)"
    return "report/registration.png: " + ", ".join(f"{b} {v['surface_median_mm']:.2f} mm" for b, v in out.items())


def claims(ctx: Context) -> str:
    validation = json.loads((ctx.folder / "report" / "validation.json").read_text())
    out = ledger.make(ctx.model, ctx.analysis, validation, progress=_every(1)(ctx.log))
    c = out["counts"]
    return (f"analysis/claims.json ({len(out['claims'])} claims: " + ", ".join(f"{v} {k}" for k, v in c.items() if v)
            + "; " + "; ".join(f"{v}: {b['reproduced']} reproduced" for v, b in out["by_variant"].items()) + ")")


def page(ctx: Context) -> str:
    path, missing = html.write(ctx.folder)
    broken = html.problems(path)
    if broken:  # the page is written from what exists: a reference to nothing is a bug here
        raise RuntimeError(f"{path}: {'; '.join(broken)}")
    return "report/index.html" + (f"; not made yet: {', '.join(missing)}" if missing else "")


STEPS = [("moment-arms", moment_arms), *((f"fig{n}", paper_figure(n)) for n in (7, 8, 9, 10, 11)),
         ("claims", claims), ("simulate", simulate), ("renders", renders), ("registration", registration),
         ("report", page)]


# what each step writes (relative to DIR): a file of these names that no mbuild command wrote is
# the user's, and is never overwritten
OUTPUTS = {"moment-arms": ["analysis/moment_arms/moment_arms.csv"],
           **{f"fig{n}": [f"analysis/fig{n}.{x}" for x in ("png", "csv", "json")] for n in (7, 8, 9, 10, 11)},
           "simulate": ["analysis/simulate_mujoco.json", "report/simulation.png"], "registration": ["report/registration.png"],
           "report": ["report/index.html"]}


def check_built(folder: Path, recipe: str, trust_edits: bool = False) -> None:
    """MbuildError unless `folder` holds a model built by `mbuild build` (stamp and report) that
    passed and is unchanged since (unless trust_edits)."""
    folder_check.read_stamp(folder, recipe)
    report = folder / "report" / "validation.json"
    if not report.is_file():
        raise MbuildError(f"no report/validation.json: not a built model's folder; rebuild it: "
                          f"mbuild build {recipe} --out {folder} --force", file=report)
    try:
        ok = isinstance(json.loads(report.read_text()), dict)
    except (OSError, UnicodeDecodeError, ValueError):
        ok = False
    if not ok:
        raise MbuildError(f"not a validation report (not a JSON object); rebuild it: mbuild build {recipe} "
                          f"--out {folder} --force", file=report)
    if not trust_edits:
        check_trusted(folder)


def _recipe_matches(folder: Path, doc: dict, recipe: Path, trust_edits: bool) -> None:
    stamp = outfolder.stamp_doc(folder) or {}
    want = stamp.get("recipe")
    if want and not trust_edits and want != recipe_digest(doc):
        raise MbuildError(f"the folder was built from another recipe (or this one changed since); rebuild it: "
                          f"mbuild build {recipe} --out {folder}, or pass --trust-edits", file=folder)


def _snapshot(folder: Path) -> dict[str, tuple]:
    out = {}
    for sub in ("analysis", "report"):
        for p in (folder / sub).rglob("*") if (folder / sub).is_dir() else ():
            if p.is_file():
                st = p.stat()
                out[p.relative_to(folder).as_posix()] = (st.st_size, st.st_mtime_ns, st.st_ino)
    return out


def run(recipe: Path, folder: Path | None = None, data: str | None = None, log=print,
        steps=None, trust_edits: bool = False, quick: bool = False) -> dict[str, tuple[str, float]]:
    """Run the steps (default all); returns step -> (result line, seconds). `quick`: Fig. 9 at one
    Sobol N (QUICK_SOBOL_N) instead of converged, and the renders skipped where MuJoCo cannot render
    offscreen (what `make` runs; `make analysis` runs it all)."""
    # before anything imports mujoco: it picks its OpenGL platform once, at import
    os.environ.setdefault("MUJOCO_GL", "egl")
    recipe = outfolder.regular_input(Path(recipe), "recipe")
    chosen = [s for s in STEPS if steps is None or s[0] in steps]

    def before_work(folder: Path) -> None:  # cheap refusals, before the recipe's stages run
        check_built(folder, str(recipe), trust_edits)
        theirs = outfolder.unregistered(folder, [r for name, _ in chosen for r in OUTPUTS.get(name, [])])
        if theirs:
            raise MbuildError(f"{theirs[0]} was not written by mbuild and this analysis would replace it; move it "
                              "away first", file=folder / theirs[0])
        for sub in ("analysis", "report"):
            outfolder.probe_writable(folder / sub, "--build")

    if folder is not None:
        before_work(Path(folder))
    log(f"loading {recipe} (the stages' cache makes this quick unless the code or data changed)")
    model, doc, _ = pipeline.load(recipe, data, log=log)
    folder = Path(folder) if folder is not None else Path("build") / model.name
    before_work(folder)
    _recipe_matches(folder, doc, recipe, trust_edits)
    if not model.muscles:
        raise MbuildError("the recipe has no muscles: there is nothing to analyse", file=str(recipe), key="muscles")
    ctx = Context(recipe, folder, data, model, log=log, quick=quick)
    times = {}
    for i, (name, fn) in enumerate(chosen):
        log(f"[{i + 1}/{len(chosen)}] {name} ...")
        t0 = time.perf_counter()
        seen = _snapshot(folder)
        try:
            line = fn(ctx)
        finally:  # what the step wrote is mbuild's, even if a later step fails
            now = _snapshot(folder)
            outfolder.register(folder, sorted(r for r, v in now.items() if seen.get(r) != v), f"analyse {name}")
        dt = time.perf_counter() - t0
        times[name] = (line, dt)
        log(f"[{i + 1}/{len(chosen)}] {name}: {line} ({dt:.1f} s)")
    return times
