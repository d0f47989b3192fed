"""The claims ledger on the real mouse (session build): at least 40 claims, each with a verdict by
the stated rules and a computed cause where not reproduced; the model's side comes from the model
(a changed parameter changes it), the Table 2 variant carries Table 2, and the page shows it."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import pytest

from mbuild.analysis import claims, fig7
from mbuild.report import ledger as page_ledger
from mbuild.stages import pipeline

from test_analysis_figs import REPO

VERDICTS = {"reproduced", "partly", "not_reproduced", "not_checked"}


@pytest.fixture(scope="module")
def model(data_root):
    return pipeline.load(REPO / "recipes" / "mouse.yaml", str(data_root))[0]


@pytest.fixture(scope="module")
def validation(built_mouse):
    return json.loads((built_mouse / "report" / "validation.json").read_text())


@pytest.fixture(scope="module")
def book(model, validation):
    return claims.ledger(model, validation, n=9, variants=("default", "table2"), fig9_n=256)


def test_ledger_has_verdicts_and_causes(book):
    entries = book["claims"]
    assert len(entries) >= 40
    assert len({e["id"] for e in entries}) == len(entries)
    for e in entries:
        assert e["verdict"] in VERDICTS and set(e["variants"]) >= {"default", "table2"}
        assert e["words"] and e["where"] and e["paper"] is not None
        if e["verdict"] in ("partly", "not_reproduced"):
            assert e["cause"]["input"] and e["cause"]["why"], e["id"]
    assert sum(book["counts"].values()) == len(entries)


def test_model_side_is_computed(model, validation, book):
    by = {e["id"]: e for e in book["claims"]}
    # the strongest hip flexor by moment is fig7's own
    rows = fig7.compute(model, n=9, muscles=[m for n, m in model.muscles.items() if n.startswith("R_")
                                             and m.group == "hindlimb"])
    top = max((r for r in rows if r["function"] == "hip flexion"), key=lambda r: r["max_moment_Nm"])
    assert by["hipflex_moment"]["model"][0] == claims.short(top["muscle"])
    # SOL: the paper's 0.59 N is not Charles's; change the model and the ledger's value follows
    assert by["t2_sol"]["verdict"] == "not_reproduced" and by["t2_sol"]["cause"]["input"] == "paper"
    assert by["t2_sol"]["variants"]["table2"]["verdict"] == "reproduced"
    other = replace(model, muscles={**model.muscles, "R_SOL": replace(model.muscles["R_SOL"], f_max=0.59)})
    f = claims.Facts(other, {"fig7": [], "fig8": [], "fig9": []}, validation)
    assert claims.query("f_max:SOL", f, {})[0] == pytest.approx(0.59)
    # Table 2's variant holds Table 2's parameters exactly
    assert by["t2_hind_lopt"]["variants"]["table2"]["value"] == 1.0


def test_verdict_rules():
    top = {"kind": "top", "paper": ["A", "B"], "ordered": True}
    assert claims.verdict(top, ["A", "B", "C"]) == "reproduced"
    assert claims.verdict(top, ["B", "A"]) == "partly"
    assert claims.verdict(top, ["C", "D", "A"]) == "not_reproduced"
    assert claims.verdict({"kind": "number", "paper": 100, "tol": 0.01}, 100.5) == "reproduced"
    assert claims.verdict({"kind": "number", "paper": 100, "tol": 0.01}, 104) == "partly"
    assert claims.verdict({"kind": "range", "paper": [-10, 30]}, [-30, 10]) == "partly"
    assert claims.verdict({"kind": "set", "paper": ["A"]}, None) == "not_checked"


def test_page_section(book, built_mouse, tmp_path):
    (tmp_path / "analysis").mkdir()
    (tmp_path / "analysis" / "claims.json").write_text(json.dumps(book, default=claims._json))
    html = page_ledger.section(tmp_path)
    assert f"{book['counts']['reproduced']} reproduced" in html and "Direction convention" in html
    assert html.count("<tr>") >= len(book["claims"])
    assert page_ledger.section(tmp_path / "nothing") is None
