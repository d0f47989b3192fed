"""The one page a person opens: DIR/report/index.html, self-contained (inline CSS, no script, no
network; images referenced by relative paths inside the built folder). It shows what exists, from
report/validation.json, the paper's tables (mbuild/data/tables), DIR/analysis/ and the renders, and lists what is missing."""

from __future__ import annotations

import json
import re
from html import escape
from pathlib import Path

import yaml

from mbuild.core.version import __version__
from mbuild.core.files import write_text
from mbuild.inputs.sources import TABLES
from mbuild.report import ledger
from mbuild.report.validation import passed, summary_lines

LEFT = re.compile(r"L[A-Z]")  # LHip_flexion, not Lumbar1_flexion: the left side mirrors the right

# (file under DIR/, caption); figures of the paper in its order
FIGURES = [
    ("report/fig6.png", "Fig. 6: hindlimb moment arms, this model's against Charles et al.'s (OpenSim), "
                        "normalised by thigh length"),
    ("report/fig6_all.png", "Fig. 6 for every hindlimb muscle: moment arm over its main coordinate, this model's "
                            "(solid) against Charles et al.'s in OpenSim (dotted), normalised by thigh length"),
    ("analysis/fig7.png", "Fig. 7: maximum moment arm and maximum isometric moment (a = 1) of every muscle "
                          "per joint function it spans; hindlimb and forelimb"),
    ("analysis/fig8.png", "Fig. 8: (A) operating range of each muscle's normalised fibre length over the DoFs it "
                          "spans; (B) where those ranges lie on the force-length curves"),
    ("analysis/fig9.png", "Fig. 9: first-order Sobol indices of moment arms (attachment points ±0.5 mm) and "
                          "moments (parameters ±10 %); the title gives the Sobol N (raised until every 95 % interval is "
                          "narrower than 0.05, unless made by the quick path at one fixed N)"),
    ("analysis/fig10.png", "Fig. 10: gracilis anterior's moment arms under ±0.5 mm variation of P_WO and P_WI"),
    ("analysis/fig11.png", "Fig. 11: moments and moment arms of the hip flexors and the elbow muscles, "
                           "zero crossings marked"),
]
RENDERS = [
    ("report/render_lateral.png", "The mouse at its rest pose, from the right"),
    ("report/render_dorsal.png", "From above"),
    ("report/render_right_forelimb.png", "Right forelimb"),
    ("report/render_left_forelimb.png", "Left forelimb"),
    ("report/render_right_hindlimb.png", "Right hindlimb"),
    ("report/render_left_hindlimb.png", "Left hindlimb"),
]
REGISTRATION = ("report/registration.png", "Charles et al.'s bones, registered, over this model's: per bone, "
                                           "two projections onto the bone's principal axes")
SIMULATION = "analysis/simulate_mujoco.json"
SIMULATION_PICTURE = ("report/simulation.png", "The MuJoCo drop from the rest pose: frames at even times, left to right")
MOMENT_ARMS = "analysis/moment_arms/moment_arms.csv"

CSS = """
body{font:14px/1.45 system-ui,sans-serif;margin:0 auto;max-width:1280px;padding:0 1.2em 3em;color:#222}
h1{font-size:1.6em;margin:.8em 0 .2em}h2{border-bottom:1px solid #ccc;margin-top:1.6em}
pre{background:#f5f5f5;padding:.6em;overflow-x:auto;font-size:12px;white-space:pre-wrap;overflow-wrap:anywhere}
table{border-collapse:collapse;font-size:12px;margin:.4em 0}td,th{border:1px solid #ddd;padding:2px 6px;text-align:right}td{white-space:nowrap}
th{background:#eee}td:first-child,th:first-child{text-align:left}
.pass{color:#176a17;font-weight:600}.fail{color:#b00;font-weight:700}.differs{color:#b05a00}
.side{display:flex;flex-wrap:wrap;gap:2em;align-items:flex-start}.side>div{flex:1 1 420px;overflow-x:auto}
figure{margin:.8em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:12px;color:#555}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(380px,1fr));gap:1em}
.missing{color:#b05a00}
"""


def _rel(path: str) -> str:
    """A path under DIR/ as seen from DIR/report/."""
    return path[len("report/"):] if path.startswith("report/") else "../" + path


def _figure(folder: Path, path: str, caption: str) -> str:
    return (f'<figure><img src="{escape(_rel(path))}" alt="{escape(caption)}">'
            f"<figcaption>{escape(caption)}</figcaption></figure>")


def _table(head: list[str], rows: list[list[str]], classes: list[str] | None = None) -> str:
    out = ["<table><thead><tr>" + "".join(f"<th>{escape(h)}</th>" for h in head) + "</tr></thead><tbody>"]
    for i, r in enumerate(rows):
        cls = f' class="{classes[i]}"' if classes and classes[i] else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{escape(c)}</td>" for c in r) + "</tr>")
    return "\n".join(out + ["</tbody></table>"])


def _range(r) -> str:
    return f"[{r[0]:g}, {r[1]:g}]"


def table1(results: dict) -> str:
    """Per Table 1 row: the paper's range beside the model's (right side and midline)."""
    doc = yaml.safe_load((TABLES / "table1.yaml").read_text())
    by_row: dict[str, list[dict]] = {}
    for r in results["ranges"]:
        if r.get("row") is not None and not LEFT.match(r["dof"]):
            by_row.setdefault(r["row"], []).append(r)
    rows, classes = [], []
    for t in doc["rows"]:
        found = by_row.get(t["dof"], [])
        model = sorted({_range(r["model"]) for r in found}) or ["not in the skeleton"]
        differs = sum(r["status"] == "differs" for r in found)
        typo = sum(r["status"].startswith("Table 1 typo") for r in found)
        matched = sum(r["status"] == "match" for r in found)
        if differs:
            status = f"{differs} differ"
        elif typo:  # an empty range in the paper ([-50, -50]): nothing to match, said as such
            status = "Table 1 typo (empty range)"
        elif found and matched == len(found):
            status = "match"
        else:
            status = "—"
        rows.append([f"{t['joint']} {t['motion']}", _range(t["range"]), ", ".join(model), str(len(found)), status])
        classes.append("differs" if differs or typo else "")
    return _table(["Table 1 row", "paper (deg)", "this model (deg)", "DoFs", "status"], rows, classes)


def table2(results: dict) -> str:
    """Every Table 2 muscle: the paper's parameters beside this model's right-side muscle."""
    doc = yaml.safe_load((TABLES / "table2.yaml").read_text())
    mine = {m["name"]: m for m in results.get("muscles", [])}
    rows, classes = [], []
    for limb in ("hindlimb", "forelimb"):
        for name, (f, lo, ls, pen, _ratio, group) in (doc.get(limb) or {}).items():
            m = mine.get(f"R_{name}")
            if m is None:
                rows.append([name, limb, f"{f:g} / —", f"{lo:g} / —", f"{ls:g} / —", f"{pen:g} / —", "", "", "not in the model"])
                classes.append("differs")
                continue
            mlo, mls = m["l_opt_m"] * 1e3, m["l_slack_m"] * 1e3
            rows.append([name, limb, f"{f:g} / {m['f_max_N']:.3g}", f"{lo:g} / {mlo:.2f}", f"{ls:g} / {mls:.2f}",
                         f"{pen:g} / {m['pennation_deg']:.2f}", f"{mlo / lo - 1:+.0%}", f"{mls / ls - 1:+.0%}",
                         ", ".join(sorted(m["provisional"]))])
            classes.append("")
    return _table(["muscle", "limb", "F_max (N) paper / model", "l_opt (mm)", "l_slack (mm)", "α_o (°)",
                   "Δ l_opt", "Δ l_slack", "provisional in the model"], rows, classes)


def simulation(folder: Path) -> str | None:
    path = folder / SIMULATION
    if not path.is_file():
        return None
    r = json.loads(path.read_text())
    # the wall time and realtime factor are this machine's of the moment: left out, so the page is
    # the same for the same model
    rows = [["engine", f"{r['engine']} ({Path(r['model']).name})"],
            ["simulated", f"{r['seconds']:.3f} s in {r['steps']} steps of {r['timestep'] * 1e3:.3g} ms"],
            ["excitation", str(r.get("extra", {}).get("excitation", ""))],
            ["verdict", "stable" if r["stable"] else "UNSTABLE"],
            ["warnings", "; ".join(r["warnings"]) or "none"],
            ["worst beyond a joint range (after 50 ms)", f"{r['max_limit_excess_deg']:.2f}° ({r['worst_joint']})"],
            ["contacts at the end", str(r["contacts"])],
            ["kinetic energy at the end", f"{r['kinetic_energy_J']:.3g} J"],
            ["mean link speed at the end", f"{r['mean_link_speed_m_s']:.3g} m/s"]]
    rows += [[k, str(v)] for k, v in r.get("extra", {}).items() if k != "excitation"]
    return _table(["MuJoCo drop from the rest pose", ""], rows)


def render_page(folder: Path) -> tuple[str, list[str]]:
    """(HTML, what is missing) for the built model in `folder`."""
    folder = Path(folder)
    results = json.loads((folder / "report" / "validation.json").read_text())
    missing: list[str] = []
    checks = passed(results)
    n_fail = sum(not ok for ok in checks.values())
    name = results["model"]
    h = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
         f"<title>mbuild report: {escape(name)}</title>", f"<style>{CSS}</style></head><body>",
         f"<h1>{escape(name)}: the built model, its validation and the paper's analyses</h1>",
         f"<p>Written by mbuild {escape(__version__)} (<code>mbuild analyse all</code>) from the files in this folder. "
         f"Validation: <span class=\"{'fail' if n_fail else 'pass'}\">{len(checks) - n_fail} of {len(checks)} checks "
         f"pass</span>. Also: <a href=\"validation.md\">validation.md</a>, <a href=\"validation.json\">validation.json</a>.</p>"]
    h.append('<p><a href="#pictures">the model</a> · <a href="#summary">validation</a> · <a href="#tables">Tables 1 '
             'and 2</a> · <a href="#figures">Figs 6–11</a> · <a href="#claims">the paper\'s claims</a> · '
             '<a href="#simulation">simulation</a></p>')
    h.append('<h2 id="pictures">The model</h2><div class="grid">')
    for path, caption in RENDERS:
        if (folder / path).is_file():
            h.append(_figure(folder, path, caption))
        else:
            missing.append(path)
    h.append("</div><p>Muscle paths: <b style=\"color:#1966f2\">hindlimb</b>, <b style=\"color:#f27308\">forelimb</b>; "
             "rendered by MuJoCo offscreen from the MJCF at its <code>rest</code> keyframe.</p>")
    if (folder / REGISTRATION[0]).is_file():
        h.append(_figure(folder, *REGISTRATION))
    elif results.get("hindlimb"):
        missing.append(REGISTRATION[0])
    h += ['<h2 id="summary">Validation summary</h2>', "<pre>" + escape("\n".join(summary_lines(results))) + "</pre>",
          "<ul>" + "".join(f"<li class=\"{'pass' if ok else 'fail'}\">{'PASS' if ok else 'FAIL'}: {escape(k)}</li>"
                           for k, ok in checks.items()) + "</ul>"]
    h += ['<h2 id="tables">Tables 1 and 2: the paper beside this model</h2><div class="side">',
          "<div><h3>Table 1: ranges of motion</h3>", table1(results)]
    if (folder / "report" / "ranges.png").is_file():
        h.append(_figure(folder, "report/ranges.png", "Ranges of motion beside Table 1 (right side and midline)"))
    h += ["</div>", "<div><h3>Table 2: muscle parameters (right side)</h3>", table2(results), "</div></div>"]
    h.append('<h2 id="figures">The paper\'s figures, reproduced</h2>')
    for path, caption in FIGURES:
        if (folder / path).is_file():
            h.append(_figure(folder, path, caption))
            links = [f'<a href="{escape(_rel(str(Path(path).with_suffix(s))))}">{escape(Path(path).stem + s)}</a>'
                     for s in (".csv", ".json") if (folder / path).with_suffix(s).is_file()]
            if links:
                h.append("<p>" + ", ".join(links) + "</p>")
            facts = (folder / path).with_suffix(".json")
            if facts.is_file():
                h.append("<details><summary>the figure's numbers</summary><pre>"
                         + escape(json.dumps(json.loads(facts.read_text()), indent=1)) + "</pre></details>")
        else:
            missing.append(path)
    if (folder / MOMENT_ARMS).is_file():
        n = len(list((folder / MOMENT_ARMS).parent.glob("*.png")))
        plots = (f"{n} plots in <code>analysis/moment_arms/</code>" if n else
                 "one plot per muscle from <code>mbuild analyse moment-arms</code>")
        h.append(f'<p>Moment arm and moment of every muscle over each DoF it spans: <a href="{escape(_rel(MOMENT_ARMS))}">'
                 f"moment_arms.csv</a>; {plots}.</p>")
    else:
        missing.append(MOMENT_ARMS)
    claims = ledger.section(folder)
    if claims is None:
        missing.append(ledger.CLAIMS)
    else:
        h.append(claims)
    h.append('<h2 id="simulation">Simulation</h2>')
    sim = simulation(folder)
    if sim is None:
        missing.append(SIMULATION)
        h.append("<p class=\"missing\">No simulation run yet.</p>")
    else:
        h.append(sim)
        if (folder / SIMULATION_PICTURE[0]).is_file():
            h.append(_figure(folder, *SIMULATION_PICTURE))
        else:
            missing.append(SIMULATION_PICTURE[0])
    if missing:
        h += ['<h2 id="missing">Not made yet</h2>',
              "<p>Run <code>mbuild analyse all RECIPE</code> to make them:</p><ul>"
              + "".join(f"<li class=\"missing\"><code>{escape(p)}</code></li>" for p in missing) + "</ul>"]
    h.append("</body></html>")
    return "\n".join(h) + "\n", missing


def write(folder: Path) -> tuple[Path, list[str]]:
    """Write DIR/report/index.html; returns its path and what is missing."""
    text, missing = render_page(folder)
    path = Path(folder) / "report" / "index.html"
    write_text(path, text)
    return path, missing


def references(path: Path) -> list[str]:
    """Every URL the page loads or links (src, href, srcset, CSS url()), in document order."""
    import re

    from lxml import html as lxml_html

    tree = lxml_html.fromstring(Path(path).read_bytes())
    out = []
    for el in tree.iter():
        for attr in ("src", "href", "data", "poster"):
            v = el.get(attr)
            if v is not None:
                out.append(v)
        if el.get("srcset"):
            out += [part.split()[0] for part in el.get("srcset").split(",") if part.strip()]
        if el.get("style"):
            out += re.findall(r"url\(\s*['\"]?([^'\")]+)", el.get("style"))
    for style in tree.iter("style"):
        out += re.findall(r"url\(\s*['\"]?([^'\")]+)", style.text or "")
    return out


def problems(path: Path) -> list[str]:
    """References of the page that are not files beside it: a scheme or an absolute path (network
    or outside the folder), a path leaving the built model's folder, or a file that does not exist."""
    from urllib.parse import unquote, urlsplit

    path = Path(path)
    top = path.parent.parent.resolve()  # DIR: the page may show DIR/analysis/ beside DIR/report/
    out = []
    for ref in references(path):
        u = urlsplit(ref)
        if u.scheme or u.netloc or ref.startswith("/"):
            out.append(f"{ref}: not a relative path")
            continue
        if not u.path:  # a fragment (#id) within the page
            continue
        target = (path.parent / unquote(u.path)).resolve()
        if top not in target.parents:
            out.append(f"{ref}: outside {top}")
        elif not target.is_file():
            out.append(f"{ref}: no such file")
    return out
