"""The report page (report/page.py) built from a hand-made figures folder: its links resolve, it
shows each picture and verdict; and, where Chromium is installed, as a browser renders it."""

from __future__ import annotations

import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from museum_lab.report import figures, page
from museum_lab.report import verdicts as V
from museum_lab.report.select import Selection
from museum_lab.report.stats import Diff

# A picture per file the page may show, each one flat colour: the browser test finds each in the screenshot.
COLOURS = {"fig3.png": (230, 25, 75), "fig3_fresh.png": (255, 225, 25), "fig4.png": (60, 180, 75),
           "fig5.png": (0, 130, 200), "fig6.png": (245, 130, 48), "robustness.png": (145, 30, 180), "search_memory_episode.gif": (70, 240, 240)}
TABLES = ["claims.md", "fig3.csv", "fig3.md", "fig3_differences.csv", "fig4.csv"]
MAP_TABLES = ["robustness.csv", "robustness.md"]
VERDICTS = {"1": V.HOLDS, "2": V.FAILS, "3": V.UNCLEAR, "4a": V.HOLDS, "4b": V.UNTESTED}


def _verdicts() -> List[V.Verdict]:
    out = []
    for claim, verdict in VERDICTS.items():
        if verdict == V.UNTESTED:
            out.append(V.untested(claim, "needs conditional episodes"))
        else:
            part = V.Part(f"difference for claim {claim}", Diff(0.5, 0.1, 4, "paired"), verdict, "a − b")
            out.append(V.Verdict(claim, verdict, (part,)))
    return out


def _selections(paper: bool) -> Dict[str, Selection]:
    jobs = pd.DataFrame({"config_hash": ["h0"], "code_current": [True]})
    return {f.key: Selection(f.experiment, 50 if paper else 2, 20000 if paper else 300, paper, {"h0": "x=1"}, jobs,
                             None) for f in figures.FIGURES}


def build(folder: Path, paper: bool = False, pictures=tuple(COLOURS)) -> Path:
    """A figures folder holding `pictures` (flat colours) and the tables, and its page."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in pictures:
        Image.new("RGB", (240, 90), COLOURS[name]).save(folder / name)
    for name in TABLES:
        (folder / name).write_text("a,b\n1,2\n")
    if "robustness.png" in pictures:  # the map's tables, as `make robustness` writes them
        (folder / "robustness.md").write_text("# Robustness map\n")
        pd.DataFrame({"family": ["tracking"], "interpretation": ["motion=random"], "paper_scale": [paper],
                      "claim_3": [V.FAILS]}).to_csv(folder / "robustness.csv", index=False)
    return figures.write_page(folder, folder, _selections(paper), _verdicts())


class _Elements(HTMLParser):
    """The page's links and pictures, and the text of each table row."""

    def __init__(self) -> None:
        super().__init__()
        self.refs: List[Tuple[str, str]] = []  # (tag, href or src)
        self.rows: List[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in ("a", "img"):
            self.refs.append((tag, a.get("href") or a.get("src")))
        if tag == "tr":
            self.rows.append("")

    def handle_data(self, data):
        if self.rows:
            self.rows[-1] += data + "|"


def parsed(text: str) -> _Elements:
    p = _Elements()
    p.feed(text)
    return p


def test_the_page_links_only_existing_files_and_shows_each_picture_verdict_and_definition(tmp_path):
    index = build(tmp_path / "figures")
    text = index.read_text()
    el = parsed(text)
    for tag, ref in el.refs:
        assert ref and "://" not in ref, (tag, ref)  # relative: no server, no network
        assert (index.parent / ref).is_file(), (tag, ref)
    assert sorted(ref for tag, ref in el.refs if tag == "img") == sorted(COLOURS)
    linked = {Path(ref).name for tag, ref in el.refs if tag == "a"}
    assert set(TABLES) | set(MAP_TABLES) | {"model.md"} <= linked
    for f in figures.FIGURES:
        assert f.title in text and all(title in text for _, title in f.companions)
        assert page._inline(f.caption) in text  # the definitions atop fig*.md, as they are
    for claim, verdict in VERDICTS.items():
        row = next(r for r in el.rows if r.startswith(f"{claim}|"))
        assert f"|{verdict}|" in row and V.CLAIMS[claim] in row, row
    assert "Quick run, NOT the paper's scale (2 episodes × 300 steps per point)" in text
    assert "<script" not in text and "<link" not in text  # self-contained


def test_the_page_says_paper_scale_and_leaves_out_what_the_folder_lacks(tmp_path):
    index = build(tmp_path / "figures", paper=True, pictures=("fig3.png", "fig4.png"))
    text = index.read_text()
    assert "Paper scale: 50 episodes × 20000 steps per point." in text and "Quick run" not in text
    assert sorted(ref for tag, ref in parsed(text).refs if tag == "img") == ["fig3.png", "fig4.png"]
    assert text.count("Robustness map: not built yet") == len(VERDICTS)
    assert "robustness.csv" not in text


def test_the_link_to_the_model_is_relative_to_where_the_page_is_read(tmp_path):
    stage = tmp_path / "figures" / ".build-x"
    build(stage)
    text = figures.write_page(stage, stage.parent, _selections(False), _verdicts()).read_text()
    doc = next(ref for tag, ref in parsed(text).refs if ref.endswith("model.md"))
    assert (stage.parent / doc).resolve() == page.MODEL_DOC and page.MODEL_DOC.is_file()


CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None)


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (apt-get install chromium): the page is "
                    "checked in a real browser only where one is")
def test_a_headless_chromium_renders_every_picture_and_verdict(tmp_path):
    index = build(tmp_path / "figures")
    shot = tmp_path / "index.png"
    common = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
              "--disable-background-networking", "--disable-component-update", "--disable-sync",
              f"--user-data-dir={tmp_path / 'profile'}"]
    url = index.resolve().as_uri()
    dom = subprocess.run([*common, "--dump-dom", url], capture_output=True, text=True, timeout=120, check=True).stdout
    el = parsed(dom)
    assert sorted(ref for tag, ref in el.refs if tag == "img") == sorted(COLOURS)
    for claim, verdict in VERDICTS.items():
        assert any(r.startswith(f"{claim}|") and f"|{verdict}|" in r for r in el.rows), claim
    subprocess.run([*common, f"--screenshot={shot}", "--window-size=1200,3000", url], capture_output=True,
                   timeout=120, check=True)
    pixels = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert pixels.shape[:2] == (3000, 1200) and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 10  # not blank
    for name, colour in COLOURS.items():  # each picture loaded and drawn: its colour is on the screen
        near = (np.abs(pixels - np.array(colour)).max(axis=2) <= 8).sum()
        assert near >= 0.5 * 240 * 90, (name, near)
