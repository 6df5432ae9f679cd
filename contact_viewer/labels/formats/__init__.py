"""Exporting intervals to other tools' formats, and importing them back.

==========  =======================================================  ==================
format      layout                                                   carries
==========  =======================================================  ==================
csv, tsv    header ``onset,duration,label,contact,source``; onset     all fields
            and duration in seconds (6 decimals), contact 1/0
json        ``{"format": "contact-viewer-intervals", "version": 1,   all fields
            "duration_s": ..., "segments": [...]}``
audacity    label track: ``start<TAB>end<TAB>label``, seconds with   times, label
            6 decimals (Audacity: File > Import > Labels)
textgrid    Praat long text format, one IntervalTier ``contact``;    times, label
            gaps are intervals with empty text, as Praat requires
==========  =======================================================  ==================

``onset,duration,label`` first keeps the CSV readable by tools that take the common
onset/duration event layout (e.g. BIDS events, pandas users); ``contact`` and ``source``
follow so nothing is lost on a round trip.

Importing makes every interval ``source="manual"`` (a person made it, in another tool).
Where a format has no contact column, contact is ``label != "ambient"``. An empty label or
``contact`` means the bag's class; ``non-contact`` / ``no-contact`` / ``noncontact`` mean
``ambient``. CSV and TSV also accept ``start,end`` (or ``start_s,end_s``) instead of
``onset,duration``, and JSON also accepts a bare list of intervals or a whole label file.
Malformed input raises LabelFileError with the line number.

Reading what the tools write (``decode_label_text`` for the bytes, then ``import_labels``):

- Text is UTF-8 (a byte-order mark is ignored) or UTF-16 with a byte-order mark, either byte
  order: Praat saves a TextGrid holding non-ASCII text as UTF-16 (big-endian, with a BOM).
  Line ends may be LF or CRLF (Windows Audacity and Praat write CRLF).
- A TextGrid may be in Praat's long or short text format, with any number of interval and
  point tiers: the tier named ``contact`` is read, else the first interval tier; its empty
  intervals are the gaps.
- An Audacity label track's spectral-selection lines (``\\<TAB>f_low<TAB>f_high``, after the
  label they belong to) are skipped, and so are point labels (start == end, or Audacity's
  old one-time ``time<TAB>label`` line), with a warning: they mark an instant, not an
  interval. A track of point labels only is an error. Times may use a decimal comma, as old
  Audacity versions wrote in some locales.

Exported times are rounded to 1 µs; an interval shorter than that after rounding cannot be
exported (it would be a zero-length interval) and a gap shorter than that is dropped.

This module picks the format by name; each family lives in its own module:
:mod:`.tables` (csv, tsv, json), :mod:`.audacity` and :mod:`.textgrid`, and what they share
(times as text, ``decode_label_text``, the collector that checks imported intervals) in
:mod:`.common`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from contact_viewer.errors import ParameterError
from contact_viewer.labels.formats.audacity import export_audacity, import_audacity
from contact_viewer.labels.formats.common import IntervalReader, decode_label_text, seconds_text
from contact_viewer.labels.formats.tables import (
    export_json,
    export_table,
    import_json,
    import_table,
)
from contact_viewer.labels.formats.textgrid import export_textgrid, import_textgrid
from contact_viewer.labels.values import TIME_DECIMALS, segments_problem
from contact_viewer.segments.segment import Segment

__all__ = ["FORMATS", "SUFFIXES", "decode_label_text", "export_labels", "format_from_path",
           "import_labels"]

#: Formats ``export_labels`` writes and ``import_labels`` reads.
FORMATS: tuple[str, ...] = ("csv", "tsv", "json", "audacity", "textgrid")

#: File suffix -> format, for choosing a format from a file name.
SUFFIXES: dict[str, str] = {
    ".csv": "csv", ".tsv": "tsv", ".json": "json", ".txt": "audacity", ".textgrid": "textgrid",
}


def format_from_path(path: Path | str) -> str:
    """The format for a file name by its suffix (``.txt`` is an Audacity label track)."""
    suffix = Path(path).suffix.lower()
    try:
        return SUFFIXES[suffix]
    except KeyError as err:
        raise ParameterError(
            f"cannot tell the label format of {Path(path).name!r} from its suffix; known: "
            f"{', '.join(SUFFIXES)} (or name the format)"
        ) from err


def _check_format(fmt: str) -> str:
    fmt = fmt.lower()
    if fmt not in FORMATS:
        raise ParameterError(f"unknown label format {fmt!r}; known: {', '.join(FORMATS)}")
    return fmt


# -- export ------------------------------------------------------------------------------

def export_labels(segments: Sequence[Segment], fmt: str, *, duration_s: float | None = None) -> str:
    """Write intervals in another tool's format.

    Args:
        segments: sorted, non-overlapping intervals, seconds.
        fmt: one of ``FORMATS``.
        duration_s: the recording's length, seconds. TextGrid uses it as the tier's end
            (default: the last interval's end); JSON stores it; the others ignore it.

    Raises:
        ParameterError: unknown format, intervals not sorted and disjoint, an interval
            shorter than 1 µs once its ends are rounded to 1 µs, or an interval ends after
            ``duration_s``.
    """
    fmt = _check_format(fmt)
    segments = tuple(segments)
    problem = segments_problem(segments)
    if problem is not None:
        raise ParameterError(f"cannot export: {problem}")
    for i, s in enumerate(segments):
        if seconds_text(s.start_s) == seconds_text(s.end_s):
            raise ParameterError(
                f"cannot export: segments[{i}] [{s.start_s}, {s.end_s}] s is shorter than the "
                f"formats' resolution (1 µs)")
    if duration_s is not None:
        if not math.isfinite(duration_s) or duration_s < 0:
            raise ParameterError(f"duration_s={duration_s!r} must be a finite time >= 0 s")
        if segments and segments[-1].end_s > duration_s + 0.5 * 10 ** -TIME_DECIMALS:
            raise ParameterError(
                f"cannot export: the last interval ends at {segments[-1].end_s} s, after "
                f"duration_s={duration_s} s"
            )
    if fmt in ("csv", "tsv"):
        return export_table(segments, "," if fmt == "csv" else "\t")
    if fmt == "json":
        return export_json(segments, duration_s)
    if fmt == "audacity":
        return export_audacity(segments)
    return export_textgrid(segments, duration_s)


# -- import ------------------------------------------------------------------------------

def import_labels(
    text: str | bytes, fmt: str, *, bag_label: str, path: Path | str | None = None,
    warnings: list[str] | None = None,
) -> tuple[Segment, ...]:
    """Read intervals written by another tool (or by ``export_labels``).

    Args:
        text: the file's contents: text (a leading byte-order mark is ignored), or its bytes
            (decoded by ``decode_label_text``: UTF-8, or UTF-16 as Praat writes it).
        fmt: one of ``FORMATS``.
        bag_label: the bag's class, for intervals labelled ``contact`` or left empty.
        path: the file, named in error messages.
        warnings: where to append a note on what was skipped (an Audacity track's point
            labels), naming the file and the lines.

    Returns:
        Sorted intervals, seconds, all ``source="manual"``.

    Raises:
        ParameterError: unknown format or invalid ``bag_label``.
        LabelFileError: malformed input (the message gives the line), overlapping
            intervals, or an interval whose end is not after its start.
    """
    fmt = _check_format(fmt)
    reader = IntervalReader(bag_label, path)
    if isinstance(text, bytes):
        text = decode_label_text(text, path)
    text = text.removeprefix("\ufeff")
    if fmt in ("csv", "tsv"):
        import_table(text, "," if fmt == "csv" else "\t", reader)
    elif fmt == "json":
        import_json(text, reader)
    elif fmt == "audacity":
        import_audacity(text, reader)
    else:
        import_textgrid(text, reader)
    if reader.notes and warnings is not None:
        where = f"{path}: " if path is not None else ""
        warnings.extend(where + note for note in reader.notes)
    return reader.result()
