"""``model.report`` and ``model.confusion``: the error cells of the confusion matrices are
marked in every form (printed table, Markdown, picture), the class colours are the
palette's, and every summary names the model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from constant_model import constant_features_model
from model_pass import predict_bag

from contact_viewer.model import load_model
from contact_viewer.model.confusion import (
    ERROR_OUTLINE,
    cell_box,
    confusion_picture,
    error_cells,
    error_list,
)
from contact_viewer.model.report import (
    build_report,
    confusion_text,
    describe_model,
    model_title,
    report_text,
)
from contact_viewer.model.summary import confusion_markdown, summary_markdown
from contact_viewer.segments.classes import CLASS_COLORS, CLASSES
from contact_viewer.synthetic import BagTruth

#: Rows truth, columns prediction (leaf, twig, trunk, ambient): three error cells, one of
#: them a single window among many right ones.
PLANTED = np.array([[40, 2, 0, 0],
                    [0, 30, 0, 0],
                    [1, 0, 25, 0],
                    [0, 0, 7, 90]], dtype=np.int64)
ERRORS = {(0, 1), (2, 0), (3, 2)}


def test_error_cells_are_the_off_diagonal_cells_with_windows() -> None:
    assert {tuple(ij) for ij in np.argwhere(error_cells(PLANTED))} == ERRORS
    assert [(e["truth"], e["prediction"], e["windows"]) for e in error_list(PLANTED, CLASSES)
            ] == [("ambient", "trunk", 7), ("leaf", "twig", 2), ("trunk", "leaf", 1)]
    assert error_list(PLANTED, CLASSES)[0]["share"] == pytest.approx(7 / 97)


def test_printed_table_marks_exactly_the_error_cells() -> None:
    lines = confusion_text(PLANTED, CLASSES, title="Confusion").splitlines()
    assert "* an error cell" in lines[0]
    rows = [line.split()[2:] for line in lines[3:]]  # after "true <class>"
    assert len(rows) == len(CLASSES)
    for i, cells in enumerate(rows):
        for j, cell in enumerate(cells):
            assert cell.endswith("*") == ((i, j) in ERRORS), (i, j, cell)
            assert int(cell.rstrip("*")) == PLANTED[i, j]
    clean = confusion_text(np.diag([3, 4]), ("contact", "no_contact"), title="Binary")
    assert "*" not in clean


def test_markdown_bolds_exactly_the_error_cells_and_lists_them() -> None:
    lines = confusion_markdown(PLANTED, CLASSES)
    rows = [line for line in lines if line.startswith("| ") and line.split("|")[1].strip()
            in CLASSES]
    assert len(rows) == len(CLASSES)
    for i, row in enumerate(rows):
        cells = [c.strip() for c in row.strip("|").split("|")[1:]]
        for j, cell in enumerate(cells):
            assert cell.startswith("**") == ((i, j) in ERRORS), (i, j, cell)
            assert int(cell.strip("*")) == PLANTED[i, j]
    text = "\n".join(lines)
    assert "| ambient -> trunk | **7** | 7.2 % |" in text
    assert "None: every labelled window" in "\n".join(confusion_markdown(np.diag([1, 2, 3, 4]),
                                                                         CLASSES))


@pytest.mark.parametrize("title", ["", "confusion (windows)"])
def test_picture_outlines_the_error_cells_and_shows_the_palette(title: str) -> None:
    picture = confusion_picture(PLANTED, CLASSES, title=title)
    for i in range(len(CLASSES)):
        x0, y0, x1, y1 = cell_box(i, 0, title=bool(title))
        # The truth names' swatches are the class colours, beside the rows.
        assert tuple(picture[(y0 + y1) // 2, 14]) == CLASS_COLORS[CLASSES[i]]
        for j in range(len(CLASSES)):
            x0, y0, x1, y1 = cell_box(i, j, title=bool(title))
            edge = tuple(picture[y0 + 1, (x0 + x1) // 2])
            assert (edge == ERROR_OUTLINE) == ((i, j) in ERRORS), (i, j, edge)
    # A single wrong window among 26 still gets a clearly red cell (not the empty shade).
    x0, y0, x1, y1 = cell_box(2, 0, title=bool(title))
    r, g, b = (int(v) for v in picture[(y0 + y1) // 2, x0 + 8])
    x0, y0, x1, y1 = cell_box(2, 1, title=bool(title))
    empty = tuple(int(v) for v in picture[(y0 + y1) // 2, x0 + 8])
    assert r > empty[0] + 60 and r > g + 40 and r > b + 40, ((r, g, b), empty)


@pytest.fixture(scope="module")
def constant_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return constant_features_model(tmp_path_factory.mktemp("models") / "always_ambient",
                                   "ambient")


def test_every_summary_names_the_model(constant_model: Path,
                                       make_bag: object, tmp_path: Path) -> None:
    assert callable(make_bag)
    truth: BagTruth = make_bag(label="twig", duration_s=5.0, contacts=((1.5, 3.5),))
    model = load_model(constant_model)
    result = predict_bag(truth.path, model)
    report = build_report([result], describe_model(model))
    title = model_title(report.model)
    assert title.startswith("always_ambient (features, ")
    assert f"id {model.model_id[:12]}" in title
    markdown = summary_markdown(report)
    assert markdown.splitlines()[0] == f"# Evaluation of {title}"
    assert report_text(report).splitlines()[0] == f"Model: {title}"
    # Every twig window is predicted ambient: the one error cell, in bold and listed.
    twig, ambient = CLASSES.index("twig"), CLASSES.index("ambient")
    assert {tuple(ij) for ij in np.argwhere(error_cells(report.metrics.confusion))} == {
        (twig, ambient)}
    n = int(report.metrics.confusion[twig, ambient])
    assert n > 0 and f"| twig -> ambient | **{n}** | 100.0 % |" in markdown
    assert report.to_dict()["confusion_errors"] == [
        {"truth": "twig", "prediction": "ambient", "windows": n, "share": 1.0}]
