"""The report page (DIR/report/index.html) opened in a real headless browser, Debian's Chromium:
it loads, no image is broken, a screenshot is taken; it references only files beside it; the renders
show the muscle groups in their colours; the registration sheet's transforms are the build's."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mbuild.report import page

REPO = Path(__file__).resolve().parents[1]
RECIPE = REPO / "recipes" / "mouse.yaml"
PROBE_ID = "mbuild-probe"
# run after the page's load event: every <img> must have decoded to a picture
PROBE = ("<script>window.addEventListener('load',function(){var b=[],im=document.images;"
         "for(var i=0;i<im.length;i++){if(!(im[i].complete&&im[i].naturalWidth>0))b.push(im[i].getAttribute('src'));}"
         "var p=document.createElement('pre');p.id='" + PROBE_ID + "';"
         "p.textContent=JSON.stringify({images:im.length,broken:b,title:document.title});document.body.appendChild(p);});"
         "</script>")


@pytest.fixture(scope="module")
def report(built_mouse, data_root, tmp_path_factory, offscreen_gl) -> Path:
    """A copy of the built mouse with the renders, the registration sheet, Fig. 8 (cheap; shown from
    ../analysis/) and the page; the slow analyses left out: the page must list them as not made."""
    from mbuild.apps import analyse as steps

    folder = tmp_path_factory.mktemp("report") / "mouse"
    shutil.copytree(built_mouse, folder)
    steps.run(RECIPE, folder, str(data_root), log=lambda s: None, steps={"renders", "registration", "fig8", "report"})
    return folder


def chromium() -> str:
    exe = shutil.which("chromium")
    if exe is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but Debian's chromium is not installed (make report-deps)")
        pytest.skip("chromium not installed (make report-deps)")
    return exe


def browse(url_path: Path, *args: str, tmp: Path) -> subprocess.CompletedProcess:
    cmd = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp / 'profile'}",
           *args, url_path.resolve().as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def probe(index: Path, tmp: Path) -> dict:
    """Open a copy of the page, beside it, with the probe script: what the browser made of its images."""
    copy = index.with_name("_probe.html")
    copy.write_text(index.read_text().replace("</body>", PROBE + "</body>"))
    try:
        res = browse(copy, "--virtual-time-budget=10000", "--dump-dom", tmp=tmp)
    finally:
        copy.unlink()
    m = re.search(f'<pre id="{PROBE_ID}">(.*?)</pre>', res.stdout, re.S)
    assert m, f"the page did not finish loading in Chromium:\n{res.stderr[-2000:]}"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def images(index: Path) -> list[str]:
    from lxml import html

    return [img.get("src") for img in html.fromstring(index.read_bytes()).iter("img")]


def test_page_loads_in_chromium_with_no_broken_image(report, tmp_path):
    index = report / "report" / "index.html"
    srcs = images(index)
    assert {f"render_{v}.png" for v in ("lateral", "dorsal", "right_hindlimb", "left_forelimb")} <= set(srcs)
    assert "../analysis/fig8.png" in srcs
    seen = probe(index, tmp_path)
    assert seen["title"] == "mbuild report: mouse"
    assert seen["images"] == len(srcs) and seen["broken"] == []
    shot = tmp_path / "index.png"
    res = browse(index, "--hide-scrollbars", "--window-size=1280,2400", f"--screenshot={shot}", tmp=tmp_path)
    assert shot.is_file(), res.stderr[-2000:]
    from PIL import Image

    px = np.asarray(Image.open(shot).convert("RGB"))
    assert px.shape == (2400, 1280, 3)
    assert len(np.unique(px.reshape(-1, 3), axis=0)) > 1000  # text, tables and renders, not a blank page


def test_chromium_probe_sees_a_broken_image(report, tmp_path):
    """The browser check can fail: the same page with one render gone reports that image broken."""
    folder = tmp_path / "mouse"
    for part in ("report", "analysis"):
        shutil.copytree(report / part, folder / part)
    (folder / "report" / "render_dorsal.png").unlink()
    seen = probe(folder / "report" / "index.html", tmp_path)
    assert seen["broken"] == ["render_dorsal.png"]


def test_page_references_only_local_files_that_exist(report):
    index = report / "report" / "index.html"
    refs = page.references(index)
    assert "render_lateral.png" in refs and "registration.png" in refs and "validation.json" in refs
    assert page.problems(index) == []
    assert "<script" not in index.read_text()


def test_reference_check_catches_network_missing_and_outside(report):
    bad = report / "report" / "_bad.html"
    bad.write_text('<html><body><img src="https://example.org/a.png"><img src="gone.png">'
                   '<a href="../../outside.txt">x</a><img src="/etc/hostname"><a href="#summary">ok</a>'
                   '<div style="background:url(//cdn.example.org/b.png)"></div></body></html>')
    try:
        found = page.problems(bad)
    finally:
        bad.unlink()
    assert [p.split(":")[0] for p in found] == ["https", "gone.png", "../../outside.txt", "/etc/hostname", "//cdn.example.org/b.png"]


def test_page_lists_what_is_missing_and_shows_no_placeholder(report):
    text = (report / "report" / "index.html").read_text()
    assert "Not made yet" in text
    for fig in ("fig7", "fig9", "fig10", "fig11"):
        assert f"<code>analysis/{fig}.png</code>" in text
        assert f'src="../analysis/{fig}.png"' not in text
    assert 'src="../analysis/fig8.png"' in text and "<code>analysis/fig8.png</code>" not in text
    assert 'href="../analysis/fig8.csv"' in text


def test_page_tables_beside_the_paper(report):
    """Table 2's cells are the paper's (sources/tables) beside this model's (validation.json)."""
    import yaml
    from lxml import html

    results = json.loads((report / "report" / "validation.json").read_text())
    t2 = yaml.safe_load((REPO / "sources" / "tables" / "table2.yaml").read_text())
    doc = html.fromstring((report / "report" / "index.html").read_bytes())
    rows = {tr[0].text_content(): [td.text_content().split(" / ") for td in tr] for tr in doc.iter("tr") if len(tr) == 9}
    mine = {m["name"]: m for m in results["muscles"]}
    for name in ("PECT", "BBS", "GM_dorsal"):
        paper = t2["hindlimb"].get(name) or t2["forelimb"][name]
        r = rows[name]
        assert [float(r[k][0]) for k in (2, 3, 4, 5)] == paper[:4]
        assert float(r[3][1]) == pytest.approx(mine[f"R_{name}"]["l_opt_m"] * 1e3, abs=0.006)
        assert float(r[4][1]) == pytest.approx(mine[f"R_{name}"]["l_slack_m"] * 1e3, abs=0.006)
    # Table 1's empty ranges (a typo in the paper) are said as such, not "match"
    t1 = {tr[0].text_content(): [td.text_content() for td in tr] for tr in doc.iter("tr") if len(tr) == 5}
    ankle = next(v for k, v in t1.items() if k.startswith("Ankle plantarflexion"))
    assert ankle[1] == "[-50, -50]" and ankle[4] == "Table 1 typo (empty range)"
    assert all(v[4] != "match" or v[1] == v[2] for v in t1.values() if v[0] != "Table 1 row")
    assert 'src="fig6_all.png"' in (report / "report" / "index.html").read_text()


def test_renders_colour_the_muscle_groups(report):
    """MuJoCo drew the tendons in their group's colour: the hindlimb close-up is mostly blue muscle,
    the forelimb close-up mostly orange, and the whole-body view shows both."""
    from PIL import Image

    from mbuild.apps.render import GROUP_RGBA

    def share(name, group):
        px = np.asarray(Image.open(report / "report" / f"render_{name}.png").convert("RGB")).astype(float)
        hue = np.array(GROUP_RGBA[group][:3]) * 255
        rgb = px / np.maximum(px.max(axis=2, keepdims=True), 1)  # shading changes brightness, not hue
        target = hue / hue.max()
        return float(np.mean(np.linalg.norm(rgb - target, axis=2) < 0.15))

    for limb in ("right_hindlimb", "left_hindlimb"):
        assert share(limb, "hindlimb") > 0.01 and share(limb, "hindlimb") > 3 * share(limb, "forelimb")
    for limb in ("right_forelimb", "left_forelimb"):
        assert share(limb, "forelimb") > 0.01 and share(limb, "forelimb") > 3 * share(limb, "hindlimb")
    assert share("lateral", "hindlimb") > 0.002 and share("lateral", "forelimb") > 0.002


def test_registration_sheet_uses_the_builds_transforms(report, data_root):
    """The sheet's registrations, recomputed (or cached), give the residuals the build reported."""
    from mbuild.analysis import registration

    regs, *_ = registration.registrations(RECIPE, str(data_root))
    built = json.loads((report / "report" / "validation.json").read_text())["hindlimb"]["registration"]
    assert set(regs) == set(built)
    for bone, r in regs.items():
        assert r.rms_residual == pytest.approx(built[bone]["rms_landmark_residual_m"], rel=1e-9)
        assert r.surface_distance["median_m"] == pytest.approx(built[bone]["surface_distance"]["median_m"], rel=1e-9)
    assert (report / "report" / "registration.png").stat().st_size > 50_000


def test_analyse_all_refuses_a_folder_that_is_not_built(tmp_path):
    (tmp_path / "report").mkdir()
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "analyse", "all", str(RECIPE), "--build", str(tmp_path)],
                         capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 2
    assert "no build stamp" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "report" / "index.html").exists() and not (tmp_path / "analysis").exists()


def test_analyse_all_names_its_steps_on_an_unknown_one(tmp_path):
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "analyse", "all", str(RECIPE), "--build", str(tmp_path),
                          "--only", "fig99"], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "unknown step 'fig99'" in res.stderr and "moment-arms, fig7, fig8, fig9, fig10, fig11" in res.stderr
