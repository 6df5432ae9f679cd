"""An evaluation folder's errors for the dataset page: the wrong windows of predictions.csv,
most confident first; a missing or malformed file is one ConfigError naming it."""

from __future__ import annotations

from pathlib import Path

import pytest

from contact_viewer.annotate.evaluation import read_evaluation
from contact_viewer.errors import ConfigError

CSV = """bag,t_start_s,t_end_s,truth,prediction,confidence,p_leaf,p_twig
a.bag,0.0,1.0,leaf,leaf,0.9,0.9,0.1
a.bag,0.5,1.5,leaf,twig,0.6,0.4,0.6
a.bag,1.0,2.0,,twig,0.7,0.3,0.7
b.bag,2.0,3.0,twig,leaf,0.95,0.95,0.05
"""


def test_errors_are_the_wrong_labelled_windows_most_confident_first(tmp_path: Path) -> None:
    (tmp_path / "predictions.csv").write_text(CSV, encoding="utf-8")
    (tmp_path / "report.json").write_text('{"model": {"title": "Audio-only features"}}')
    ev = read_evaluation(tmp_path)
    assert [(e.bag, e.start_s, e.kind) for e in ev.errors] == [
        ("b.bag", 2.0, "twig -> leaf"), ("a.bag", 0.5, "leaf -> twig")]
    assert ev.windows == {"a.bag": 2, "b.bag": 1}  # the unlabelled window is not counted
    assert ev.errors_by_bag() == {"b.bag": 1, "a.bag": 1}
    assert ev.model == "Audio-only features"
    assert ev.errors[0].to_json()["confidence"] == 0.95


def test_a_bad_folder_is_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"no predictions\.csv"):
        read_evaluation(tmp_path)
    (tmp_path / "predictions.csv").write_text("bag,truth\na.bag,leaf\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="missing column"):
        read_evaluation(tmp_path)
    (tmp_path / "predictions.csv").write_text(CSV.replace("0.95", "high"), encoding="utf-8")
    with pytest.raises(ConfigError, match="line 5"):
        read_evaluation(tmp_path)
