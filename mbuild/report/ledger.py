"""The report page's claims ledger: DIR/analysis/claims.json (mbuild.analysis.claims, `mbuild analyse
all` step `claims`) as a table, the paper's words and value beside the model's, each variant's
verdict side by side, and the cause of each claim the default build does not reproduce."""

from __future__ import annotations

import json
from html import escape
from pathlib import Path

CLAIMS = "analysis/claims.json"
SHORT = {"reproduced": "yes", "partly": "partly", "not_reproduced": "no", "not_checked": "–"}
CLASS = {"reproduced": "pass", "partly": "differs", "not_reproduced": "fail", "not_checked": "missing"}


def _v(x) -> str:
    if isinstance(x, list):
        return ", ".join(str(i) for i in x) if x else "none"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def section(folder: Path) -> str | None:
    """The ledger's HTML, or None if analysis/claims.json was not made."""
    path = Path(folder) / CLAIMS
    if not path.is_file():
        return None
    d = json.loads(path.read_text())
    variants = [v for v in ("default", "table2", "modenese", "posture", "charles", "opposite")
                if any(v in c["variants"] for c in d["claims"])]
    n = len(d["claims"])
    c = d["counts"]
    h = ['<h2 id="claims">The paper\'s claims, computed</h2>',
         f"<p>{n} checkable claims of the paper's Results, captions and Tables 1–2 "
         f"(<code>sources/tables/claims.yaml</code>: the paper's words and values; the model's values computed by "
         f"<code>mbuild.analysis.claims</code> from the analyses, never typed). Default build: "
         f"<span class=\"pass\">{c.get('reproduced', 0)} reproduced</span>, "
         f"<span class=\"differs\">{c.get('partly', 0)} partly</span>, "
         f"<span class=\"fail\">{c.get('not_reproduced', 0)} not reproduced</span>"
         + (f", {c['not_checked']} not checked" if c.get("not_checked") else "")
         + ". Causes of those not reproduced: " + ", ".join(f"{k} {v}" for k, v in sorted(d["causes"].items()))
         + f'. Data: <a href="../{CLAIMS}">claims.json</a>.</p>',
         "<p><b>Variants</b> (the same analyses recomputed): "
         + "; ".join(f"<b>{escape(k)}</b>: {escape(v)}" for k, v in d["variants"].items() if k in variants)
         + "; <b>opposite</b>: the claim read in the DoF's other direction (a label convention's test).</p>",
         "<table><tr><th>by variant</th>" + "".join(f"<th>{escape(v)}</th>" for v in variants) + "</tr>"
         + "".join("<tr><td>" + escape(k) + "</td>" + "".join(f"<td>{d['by_variant'].get(v, {}).get(k, '')}</td>"
                                                              for v in variants) + "</tr>"
                   for k in ("reproduced", "partly", "not_reproduced")) + "</table>",
         f"<details><summary>verdict rules</summary><pre>{escape(d['rules'])}</pre></details>",
         f"<p><b>Direction convention.</b> {escape(d['convention'])}</p>"]
    rows = ["<tr><th>claim</th><th>where</th><th>paper</th><th>model (default)</th>"
            + "".join(f"<th>{escape(v)}</th>" for v in variants) + "<th>cause (computed in this run)</th></tr>"]
    for e in d["claims"]:
        cells = "".join(
            f"<td class=\"{CLASS[e['variants'][v]['verdict']]}\">{SHORT[e['variants'][v]['verdict']]}</td>"
            if v in e["variants"] else "<td></td>" for v in variants)
        cause = e.get("cause")
        rows.append(
            f"<tr><td style=\"white-space:normal;text-align:left;max-width:28em\">{escape(e['words'])}</td>"
            f"<td style=\"white-space:normal;text-align:left\">{escape(e['where'])}</td><td>{escape(_v(e['paper']))}</td>"
            f"<td style=\"white-space:normal;text-align:left;max-width:22em\" title=\"{escape(e['detail'])}\">"
            f"{escape(_v(e['model']))}</td>{cells}"
            f"<td style=\"white-space:normal;text-align:left;max-width:34em\">"
            + (f"<b>{escape(cause['input'])}</b>: {escape(cause['why'])}" if cause else "") + "</td></tr>")
    h.append("<div style=\"overflow-x:auto\"><table>" + "".join(rows) + "</table></div>")
    inv = d.get("investigations")
    if inv:
        h.append("<h3>What is mbuild's, what is the paper's</h3><ul>"
                 + "".join(f"<li><b>{escape(k)}</b>: {escape(v['finding'])}</li>" for k, v in inv.items()) + "</ul>")
    return "\n".join(h)
