"""``report.md`` and the summary recording's documents: what to look at first, then the tables.

:func:`review_markdown` is what a reader needs first (the summary recording shows it at the
top left, ``report.md`` opens with it): what the figures cannot say (a class absent from the
truth, a class training barely saw), the trials ranked by errors, and the most confident
errors, each with the shell command that opens its bag at that moment with the model's
lanes (``contact-viewer BAG --model DIR --at T``; T the window's centre, seconds from the
bag's first message). Rerun 0.41 has no link that opens a recording at a time: its
``#when=timeline@time`` URL fragment is read on catalog-server dataset URLs only (an .rrd
file or a URL to one takes none, checked), and ``recording://`` links only select an entity
of the recording shown. :func:`tables_markdown` holds Tables I and II, the per-class table
and the confusion matrices.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from contact_viewer.model.confusion import error_cells, error_list
from contact_viewer.model.report import EvaluationReport, class_figures, model_title, summary_row
from contact_viewer.units import span_text


def review_markdown(report: EvaluationReport) -> str:
    """Notes, trials ranked by errors and the most confident errors with their commands."""
    m = report.metrics
    lines = [f"# Evaluation of {model_title(report.model)}", "",
             f"{len(report.results)} trials, {m.n} labelled windows (window rule "
             f"`{report.window_rule}`); tables below.", ""]
    for note in report.notes:
        lines.append(f"**Note:** {note}.")
    for bag, side in sorted(report.seen_in_training.items()):
        lines.append(f"**Seen in training:** `{bag}` was a {side} bag of this model: its "
                     "figures are no test of the model.")
    if report.notes or report.seen_in_training:
        lines.append("")
    lines += ["## Trials ranked by errors", "",
              "| Trial | Errors | Windows | Error rate | Macro F-1 (its classes) | Truth from |",
              "|---|---:|---:|---:|---:|---|"]
    for r in report.trials_by_errors():
        lines.append(f"| {r['trial']} | {r['errors']} | {r['n']} | {r['error_rate']:.2f} | "
                     f"{r['macro_f1']:.2f} | {r['truth_source']} |")
    errors = report.confident_errors()
    lines += ["", "## Most confident errors (open one: run its command)", ""]
    if errors:
        lines += ["| Trial | Time (s) | Truth -> prediction | Confidence | Open it |",
                  "|---|---|---|---:|---|"]
        for e in errors:
            lines.append(f"| {e['trial']} | {span_text(e['t_start_s'], e['t_end_s'], unit='')} "
                         f"| {e['truth']} -> {e['prediction']} | {e['confidence']:.2f} | "
                         f"`{e['command']}` |")
    else:
        lines.append("None.")
    for f in report.failed:
        lines.append(f"\n**Not evaluated:** `{f['bag']}`: {f['error']}")
    return "\n".join(lines) + "\n"


def tables_markdown(report: EvaluationReport) -> str:
    """Tables I and II, the per-class table, the confusion matrix and errors by kind."""
    m = report.metrics
    s = summary_row(m)
    b = m.binary
    name = report.model.get("modality", "model")
    over = m.averages_over()
    n = int(m.support.sum())
    lines = ["# Tables", "",
             f"Model `{report.model.get('directory')}` ({report.model.get('kind')}, "
             f"{report.model.get('window_s')} s windows every {report.model.get('stride_s')} s).",
             "", f"## Table I: multiclass (macro over {over}, scikit-learn's default)", "",
             "| Modality | F-1 | Precision | Recall |",
             "|---|---:|---:|---:|", f"| {name} | {s['f1']:.2f} | {s['precision']:.2f} | "
                                      f"{s['recall']:.2f} |", "",
             "## Table II: binary (contact, the positive class, vs no contact)", "",
             "| Modality | F-1 | Precision | Recall |", "|---|---:|---:|---:|",
             f"| {name} | {b.shown('f1')} | {b.shown('precision')} | {b.shown('recall')} |",
             "", f"## Per class (averages over {over})", "",
             "| Class | Precision | Recall | F-1 | Support |", "|---|---:|---:|---:|---:|"]
    for i, c in enumerate(m.classes):
        label = c if m.present[i] else f"{c} (absent)"
        lines.append(f"| {label} | " + " | ".join(class_figures(m, i))
                     + f" | {int(m.support[i])} |")
    lines += [f"| accuracy | | | {m.accuracy:.2f} | {n} |",
              f"| macro avg | {m.macro_precision:.2f} | {m.macro_recall:.2f} | "
              f"{m.macro_f1:.2f} | {n} |",
              f"| weighted avg | {m.weighted_precision:.2f} | {m.weighted_recall:.2f} | "
              f"{m.weighted_f1:.2f} | {n} |"]
    lines += confusion_markdown(m.confusion, m.classes)
    return "\n".join(lines) + "\n"


def summary_markdown(report: EvaluationReport) -> str:
    """``report.md``: :func:`review_markdown`, then :func:`tables_markdown`."""
    return review_markdown(report) + "\n" + tables_markdown(report)


def confusion_markdown(confusion: npt.NDArray[np.int64], classes: Sequence[str]) -> list[str]:
    """The confusion matrix as Markdown lines, error cells in bold, then the errors most
    windows first."""
    wrong = error_cells(confusion)
    lines = ["", "## Confusion matrix (rows truth, columns prediction; windows; errors in "
                 "bold)", "", "| truth / prediction | " + " | ".join(classes) + " |",
             "|---|" + "---:|" * len(classes)]
    lines += [f"| {c} | " + " | ".join(f"**{int(v)}**" if wrong[i, j] else str(int(v))
                                       for j, v in enumerate(confusion[i])) + " |"
              for i, c in enumerate(classes)]
    errors = error_list(confusion, classes)
    lines += ["", "## Errors by kind", ""]
    if not errors:
        return [*lines, "None: every labelled window was predicted right."]
    lines += ["| Truth -> prediction | Windows | Share of the truth's windows |",
              "|---|---:|---:|"]
    return lines + [f"| {e['truth']} -> {e['prediction']} | **{e['windows']}** | "
                    f"{100 * e['share']:.1f} % |" for e in errors]
