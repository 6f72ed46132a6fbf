"""The report's formats: a self-contained HTML page and a PDF that opens and has pages; `urbanexp ui`'s
command line."""

import shutil
import subprocess
import sys

import pytest

from urbanexp.platform.errors import UrbanexpError
from urbanexp.reports.build import _tables, write_pdf
from urbanexp.reports.claims import claims_table
from urbanexp.reports.figures import build_panels
from urbanexp.reports.html import ReportContent, render_html
from urbanexp.reports.plotting import figure_bytes
from urbanexp.reports.ui import UI_HOST, ui_arguments


def _content(records) -> ReportContent:
    frame = records(
        [
            {"agent": a, "seed": s, "run_id": f"r-{a}", "job": f"eval-{a}", "completion_time": 90.0 + s}
            for a in ("ppo-gnn", "astar")
            for s in range(6)
        ]
    )
    panels = build_panels(frame, records([]).iloc[0:0])
    pngs = {p.name: figure_bytes(p.figure) for p in panels if not p.missing}
    return ReportContent(
        "smoke",
        "0" * 32,
        "sqlite:///x.db",
        len(frame),
        ["town-grid"],
        panels,
        pngs,
        claims_table({p.spec.key: p for p in panels}),
        _tables(frame),
    )


def test_html_embeds_the_figures_and_says_which_stage_fills_each_missing_panel(records):
    page = render_html(_content(records))
    assert page.count('src="data:image/png;base64,') >= 4  # 3a, 3b, 4a, 5c... drawn panels, embedded
    assert "http" not in page.split("<body>")[1].split("MLflow")[0]  # nothing fetched from the network
    for key in ("3a", "3b", "4a", "7b", "6a"):
        assert f'id="fig{key}"' in page
    assert "not measured (no records of this stage): a `grid` stage over obstacle density" in page
    assert "Paper vs measured" in page and "102 vs 125" in page
    assert "r-astar" in page  # captions name the MLflow runs


def test_the_pdf_opens_and_page_one_renders(records, tmp_path):
    if shutil.which("pdftoppm") is None:
        pytest.fail("pdftoppm is missing: install poppler-utils (.ci/run does)")
    page = tmp_path / "index.html"
    page.write_text(render_html(_content(records)))
    pdf = write_pdf(page, tmp_path / "report.pdf")
    assert pdf.read_bytes().startswith(b"%PDF")
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
    assert int(info.split("Pages:")[1].split()[0]) >= 3
    subprocess.run(["pdftoppm", "-png", "-r", "40", "-f", "1", "-l", "1", str(pdf), str(tmp_path / "page")], check=True)
    png = next(tmp_path.glob("page*.png"))
    assert png.stat().st_size > 5_000  # a page with text and tables, not a blank one


def test_ui_binds_to_loopback_on_the_store(tmp_path):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    args = ui_arguments(uri, 5123)
    assert args[:4] == [sys.executable, "-m", "mlflow", "ui"]
    assert args[args.index("--backend-store-uri") + 1] == uri
    assert args[args.index("--host") + 1] == UI_HOST == "127.0.0.1"
    assert args[args.index("--port") + 1] == "5123"
    assert args[args.index("--default-artifact-root") + 1] == (tmp_path / "mlartifacts").resolve().as_uri()


@pytest.mark.parametrize("uri, port", [("http://127.0.0.1:5000", 5000), ("sqlite:///x.db", 70000)])
def test_ui_refuses_a_server_uri_and_a_bad_port_in_one_line(uri, port):
    with pytest.raises(UrbanexpError) as error:
        ui_arguments(uri, port)
    assert "\n" not in str(error.value)
