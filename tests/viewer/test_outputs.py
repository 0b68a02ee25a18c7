"""simulate, goto and reproduce write one viewer per run beside their other outputs, and the
report links them and shows an animation per experiment."""

import base64
import io
import json
import re
from pathlib import Path

import pytest

from passivearm.cli import main

# no importorskip("imageio"): the report's GIF needs Pillow only (the base install)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _data(page: Path) -> dict:
    text = page.read_text()
    m = re.search(r"<script id='run-data' type='application/json'>(.*?)</script>", text, re.S)
    return json.loads(m.group(1).replace("<\\/", "</"))


def test_simulate_writes_a_viewer(tmp_path):
    from passivearm.scenario import run_scenario

    r = run_scenario(EXAMPLES / "step_y.toml", tmp_path)
    page = tmp_path / f"{r['scenario'].name}_viewer.html"
    assert page in r["files"]
    d = _data(page)
    res = r["result"]
    assert d["kind"] == "planar" and d["joint_names"] == list(res.joint_names)
    assert d["t"][-1] == pytest.approx(res.t[-1]) and d["index"][-1] == len(res.t) - 1
    assert d["map"] is not None and d["map"]["controlled"] == list(res.controlled)


def test_goto_writes_a_viewer(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["goto", "0.3", "0.1", "--out", str(out), "--no-plot"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert Path(s["viewer"]).name == "goto_viewer.html"
    d = _data(out / "goto_viewer.html")
    assert d["goal"][:2] == pytest.approx([0.3, 0.1])
    # the brake locks and releases during the move, and the page carries it
    locked = [row[1] for row in d["locked"]]
    assert 0 in locked and 1 in locked


def test_report_links_the_viewers_and_shows_the_animation(tmp_path):
    from PIL import Image

    from passivearm.cli.reproduce import reproduce

    out = reproduce(tmp_path, quick=True, only=["fig6"], progress=lambda s: None)
    html = Path(out["report"]).read_text()
    for run in ("psi_pos", "psi_neg"):
        page = tmp_path / f"fig6_{run}_viewer.html"
        assert page.is_file() and f"href='fig6_{run}_viewer.html'" in html
    gifs = re.findall(r'src="data:image/gif;base64,([^"]+)"', html)
    assert len(gifs) == 1
    with Image.open(io.BytesIO(base64.b64decode(gifs[0]))) as im:
        assert im.n_frames > 10 and im.size[0] <= 480
    assert (tmp_path / "fig6_animation.gif").is_file()
    out2 = reproduce(tmp_path / "nv", quick=True, only=["fig6"], progress=lambda s: None,
                     viewers=False)
    assert not list(Path(tmp_path / "nv").glob("*_viewer.html"))
    assert "data:image/gif" not in Path(out2["report"]).read_text()
