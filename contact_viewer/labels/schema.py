"""The label file: one JSON document per bag, versioned and validated on every read.

A label file (``BAG.contact.json``) records the intervals of one bag, how they were made
(preset, parameters, algorithm version, and the reading of the audio they were made from)
and every edit a person made to them::

    {
      "schema_version": 3,
      "bag_name": "umass_tree1_robot_leaf2.bag",
      "fingerprint": {"size": 412345678, "blake2b_sampled": "9f2c...e1"},
      "label": "leaf",
      "preset": "paper",
      "params": {"frame_length": 512, "hop_length": 128, ...},
      "algorithm_version": 1,
      "reading": {"audio_topic": "/audio", "format": "F32LE", "sample_rate_hz": 44100,
                  "channels": 2, "clock": "receive", "stamp": "end", "audio_offset_s": 0.005,
                  "duration_s": 12.345678, "denoise": "off", "noise_ref": null,
                  "recorder": "sounddevice_ros"},
      "segments": [
        {"start_s": 0.0, "end_s": 3.2, "contact": false, "label": "ambient", "source": "auto"},
        {"start_s": 3.2, "end_s": 7.85, "contact": true, "label": "leaf", "source": "manual"}
      ],
      "history": [
        {"op": "set_end", "args": {"t": 7.85}, "user": "ana", "time": "2025-05-01T10:02:03.120Z"}
      ],
      "created_by": "contact-viewer 0.1.0",
      "created_at": "2025-05-01T10:00:00.000Z",
      "updated_at": "2025-05-01T10:02:03.120Z",
      "review": {"user": "ana", "time": "2025-05-01T10:05:00.000Z"}
    }

Times of intervals are seconds from the bag's first message, stored to the microsecond
(``LabelFile`` rounds them on construction, so a document equals its own reload). Adding,
renaming or re-typing a field means bumping ``SCHEMA_VERSION``: a file from a newer schema
is refused rather than half-read, and unknown fields are refused rather than dropped on the
next save.

``reading`` (new in schema 2, :class:`~contact_viewer.labels.reading.Reading`, in its own
module) says how the audio was decoded when the automatic intervals were made: the same
bytes read with another rate, channel count or sample coding are another signal, and
intervals made from it do not fit this one. It is ``null`` when that is not known: a
schema-1 file loads as schema 2 with ``reading`` null (its intervals are kept as they are;
``session.label_file.check_labels`` says it cannot check them). ``review`` (schema 4,
:class:`Review`) says who marked the bag reviewed and when (``annotate DIR``'s dataset page);
``null`` until someone does, and for every older file. What makes each value valid
(times, class names, UTC times, interval lists) is in :mod:`.values`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.reading import Reading
from contact_viewer.labels.values import (
    TIME_DECIMALS,
    is_int,
    is_number,
    label_problem,
    segments_problem,
    time_problem,
    utc_now,
)
from contact_viewer.segments.segment import Segment
from contact_viewer.version import __version__

#: The schema this version of the tool writes and the newest it reads. 2 added ``reading``,
#: 3 its ``recorder`` (a schema-2 reading loads with the recorder ``unknown``), 4 ``review``
#: (older files load with ``review`` null).
SCHEMA_VERSION = 4

_HEX_RE = re.compile(r"^[0-9a-f]+$")

_FIELDS = (
    "schema_version", "bag_name", "fingerprint", "label", "preset", "params",
    "algorithm_version", "reading", "segments", "history", "created_by", "created_at",
    "updated_at", "review",
)
_BEFORE_REVIEW = tuple(f for f in _FIELDS if f != "review")
#: The fields of each schema version a file may have (version 1 had no ``reading``, versions
#: before 4 no ``review``).
_FIELDS_OF = {1: tuple(f for f in _BEFORE_REVIEW if f != "reading"), 2: _BEFORE_REVIEW,
              3: _BEFORE_REVIEW, 4: _FIELDS}


@dataclass(frozen=True)
class Edit:
    """One entry of a label file's history.

    Attributes:
        op: the edit's name (``split``, ``relabel``, ``replace_auto``, ...).
        args: its arguments, JSON values only (times in seconds).
        user: who made it.
        time: when, ISO-8601 UTC.
    """

    op: str
    args: Mapping[str, Any]
    user: str
    time: str

    def __post_init__(self) -> None:
        # A private copy: the caller's dict can change later without changing the history.
        if isinstance(self.args, Mapping):
            object.__setattr__(self, "args", dict(self.args))

    def to_dict(self) -> dict[str, Any]:
        return {"op": self.op, "args": dict(self.args), "user": self.user, "time": self.time}


@dataclass(frozen=True)
class Review:
    """Who marked a bag reviewed, and when.

    Attributes:
        user: who (a non-empty name).
        time: when, ISO-8601 UTC.
    """

    user: str
    time: str

    def to_dict(self) -> dict[str, str]:
        return {"user": self.user, "time": self.time}

    @classmethod
    def from_dict(cls, data: object, path: Path | str | None = None) -> Review:
        if not isinstance(data, dict) or set(data) != {"user", "time"}:
            raise LabelFileError("review must be null or an object with exactly the keys "
                                 "time, user", path=path)
        review = cls(data["user"], data["time"])
        problem = _review_problem(review)
        if problem is not None:
            raise LabelFileError(f"review: {problem}", path=path)
        return review


@dataclass(frozen=True, kw_only=True)
class LabelFile:
    """The contents of one label file (see the module docstring for the JSON form).

    Construction validates everything (raising LabelFileError without a path), so an
    invalid document cannot exist in memory and cannot be saved.

    Attributes:
        schema_version: version of this layout (``SCHEMA_VERSION``).
        bag_name: the bag's file or folder name, for people; identity is the fingerprint.
        fingerprint: ``{"size": bytes, "blake2b_sampled": hex}`` (``Fingerprint.to_dict()``).
        label: the bag's class (contact intervals default to it).
        preset: name of the preset the parameters came from, or None if hand-tuned.
        params: segmentation parameters (``SegmentationParams.to_dict()``), numbers only.
        algorithm_version: ``ALGORITHM_VERSION`` of the segmentation that made the auto
            intervals.
        reading: how the audio was decoded when the auto intervals were made, or None
            when that is not known (files of schema 1).
        segments: sorted, non-overlapping intervals, seconds from the bag's first message.
        history: edits in the order they were applied.
        created_by: tool and version that first wrote the file.
        created_at, updated_at: ISO-8601 UTC.
        review: who marked the bag reviewed and when, or None.
    """

    bag_name: str
    fingerprint: Mapping[str, Any]
    label: str
    preset: str | None
    params: Mapping[str, float | int]
    algorithm_version: int
    segments: tuple[Segment, ...]
    reading: Reading | None = None
    history: tuple[Edit, ...] = ()
    created_by: str = f"contact-viewer {__version__}"
    created_at: str = field(default_factory=utc_now)
    updated_at: str = ""
    review: Review | None = None
    schema_version: int = SCHEMA_VERSION

    def __post_init__(self) -> None:
        # Rounding here (not only when writing) makes from_json(to_json(doc)) == doc.
        rounded = tuple(_rounded(seg) for seg in self.segments)
        object.__setattr__(self, "segments", rounded)
        object.__setattr__(self, "history", tuple(self.history))
        object.__setattr__(self, "fingerprint", dict(self.fingerprint))
        object.__setattr__(self, "params", dict(self.params))
        if not self.updated_at:
            object.__setattr__(self, "updated_at", self.created_at)
        problem = _problem(self)
        if problem is not None:
            raise LabelFileError(problem)

    def replace(self, **changes: Any) -> LabelFile:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema_version": self.schema_version,
            "bag_name": self.bag_name,
            "fingerprint": dict(self.fingerprint),
            "label": self.label,
            "preset": self.preset,
            "params": dict(self.params),
            "algorithm_version": self.algorithm_version,
            "reading": None if self.reading is None else self.reading.to_dict(),
            "segments": [seg.to_dict() for seg in self.segments],
            "history": [edit.to_dict() for edit in self.history],
            "created_by": self.created_by,
            "created_at": self.created_at,
            "updated_at": self.updated_at,
            "review": None if self.review is None else self.review.to_dict(),
        }

    def to_json(self) -> str:
        """The document as pretty JSON (UTF-8, one interval or edit per line, so that diffs
        of hand-corrected files stay readable), fields in the documented order."""
        return "".join(self.iter_json())

    def iter_json(self) -> Iterator[str]:
        """``to_json()`` in pieces, one line at a time, for writing a long history without
        building it in memory first."""
        yield "{\n"
        items = list(self.to_dict().items())
        for n, (key, value) in enumerate(items):
            end = ",\n" if n + 1 < len(items) else "\n"
            yield f"  {json.dumps(key)}: "
            if key in ("segments", "history") and value:
                yield "[\n"
                for i, item in enumerate(value):
                    sep = ",\n" if i + 1 < len(value) else "\n"
                    yield "    " + json.dumps(item, ensure_ascii=False, allow_nan=False) + sep
                yield "  ]" + end
            else:
                yield json.dumps(value, ensure_ascii=False, allow_nan=False) + end
        yield "}\n"

    @classmethod
    def from_json(cls, text: str, path: Path | str | None = None) -> LabelFile:
        """Parse and validate a label file's text.

        Args:
            text: the file's contents.
            path: the file, named in error messages.

        Raises:
            LabelFileError: the text is not JSON, is from a newer schema, or any field is
                missing, unknown, of the wrong type or out of range (the message names the
                file and the field).
        """
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise LabelFileError(
                f"not valid JSON (line {err.lineno}, column {err.colno}: {err.msg})", path=path
            ) from err
        return cls.from_dict(data, path)

    @classmethod
    def from_dict(cls, data: object, path: Path | str | None = None) -> LabelFile:
        """Validate a decoded JSON object (see ``from_json``)."""
        if not isinstance(data, dict):
            raise LabelFileError(f"expected a JSON object, found {type(data).__name__}",
                                 path=path)
        version = data.get("schema_version")
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise LabelFileError(
                f"schema_version must be a positive integer, found {version!r}", path=path
            )
        if version > SCHEMA_VERSION:
            raise LabelFileError(
                f"the file has schema version {version}; this contact-viewer ({__version__}) "
                f"reads version {SCHEMA_VERSION} at most: upgrade contact-viewer", path=path
            )
        fields = _FIELDS_OF[version]
        missing = [name for name in fields if name not in data]
        unknown = sorted(set(data) - set(fields))
        if missing:
            raise LabelFileError(f"missing field(s): {', '.join(missing)}", path=path)
        if unknown:
            raise LabelFileError(
                f"unknown field(s) for schema version {version}: {', '.join(unknown)}", path=path
            )
        if not isinstance(data["segments"], list):
            raise LabelFileError("segments must be a list", path=path)
        if not isinstance(data["history"], list):
            raise LabelFileError("history must be a list", path=path)
        segments = tuple(
            _segment_from(item, f"segments[{i}]", path) for i, item in enumerate(data["segments"])
        )
        history = tuple(
            _edit_from(item, f"history[{i}]", path) for i, item in enumerate(data["history"])
        )
        for name in ("fingerprint", "params"):
            if not isinstance(data[name], dict):
                raise LabelFileError(f"{name} must be an object", path=path)
        # Schema 1 had no reading: it loads as the current schema with the reading unknown.
        reading = data.get("reading")
        if reading is not None:
            reading = Reading.from_dict(reading, path)
        review = data.get("review")
        if review is not None:
            review = Review.from_dict(review, path)
        try:
            return cls(
                schema_version=SCHEMA_VERSION,
                bag_name=data["bag_name"],
                fingerprint=data["fingerprint"],
                label=data["label"],
                preset=data["preset"],
                params=data["params"],
                algorithm_version=data["algorithm_version"],
                reading=reading,
                segments=segments,
                history=history,
                created_by=data["created_by"],
                created_at=data["created_at"],
                updated_at=data["updated_at"],
                review=review,
            )
        except LabelFileError as err:
            raise LabelFileError(err.message, path=path) from err


def _rounded(seg: Segment) -> Segment:
    if not isinstance(seg, Segment):
        raise LabelFileError(f"segments must hold Segment objects, found {type(seg).__name__}")
    start, end = seg.start_s, seg.end_s
    if is_number(start) and is_number(end) and math.isfinite(start) and math.isfinite(end):
        # round() of -0.0 stays -0.0; "+ 0.0" normalises it so equality and JSON agree.
        start = round(float(start), TIME_DECIMALS) + 0.0
        end = round(float(end), TIME_DECIMALS) + 0.0
    return Segment(start, end, seg.contact, seg.label, seg.source)


def _problem(doc: LabelFile) -> str | None:
    """The first thing wrong with ``doc``, or None."""
    if not is_int(doc.schema_version) or not 1 <= doc.schema_version <= SCHEMA_VERSION:
        return f"schema_version must be an integer in [1, {SCHEMA_VERSION}], " \
               f"found {doc.schema_version!r}"
    for name in ("bag_name", "created_by"):
        value = getattr(doc, name)
        if not isinstance(value, str) or not value:
            return f"{name} must be a non-empty string, found {value!r}"
    problem = label_problem(doc.label)
    if problem is not None:
        return f"label (the bag's class): {problem}"
    fp = doc.fingerprint
    if set(fp) != {"size", "blake2b_sampled"}:
        return f"fingerprint must have exactly size and blake2b_sampled, found {sorted(fp)}"
    if not is_int(fp["size"]) or fp["size"] < 0:
        return f"fingerprint.size must be an integer >= 0 (bytes), found {fp['size']!r}"
    sha = fp["blake2b_sampled"]
    if not isinstance(sha, str) or not _HEX_RE.match(sha):
        return f"fingerprint.blake2b_sampled must be lowercase hex, found {sha!r}"
    if doc.preset is not None and (not isinstance(doc.preset, str) or not doc.preset):
        return f"preset must be a name or null, found {doc.preset!r}"
    for key, value in doc.params.items():
        if not isinstance(key, str):
            return f"params keys must be strings, found {key!r}"
        if not is_number(value) or not math.isfinite(value):
            return f"params.{key} must be a finite number, found {value!r}"
    if not is_int(doc.algorithm_version) or doc.algorithm_version < 1:
        return f"algorithm_version must be a positive integer, found {doc.algorithm_version!r}"
    if doc.reading is not None and not isinstance(doc.reading, Reading):
        return f"reading must be a Reading or None, found {type(doc.reading).__name__}"
    if doc.review is not None:
        problem = _review_problem(doc.review)
        if problem is not None:
            return f"review: {problem}"
    for name in ("created_at", "updated_at"):
        problem = time_problem(getattr(doc, name), name)
        if problem is not None:
            return problem
    problem = segments_problem(doc.segments)
    if problem is not None:
        return problem
    for i, edit in enumerate(doc.history):
        problem = _edit_problem(edit)
        if problem is not None:
            return f"history[{i}]: {problem}"
    return None


def _review_problem(review: Review) -> str | None:
    if not isinstance(review, Review):
        return f"must be a Review or None, found {type(review).__name__}"
    if not isinstance(review.user, str) or not review.user:
        return f"user must be a non-empty string, found {review.user!r}"
    return time_problem(review.time, "time")


def _edit_problem(edit: Edit) -> str | None:
    if not isinstance(edit, Edit):
        return f"must be an Edit, found {type(edit).__name__}"
    if not isinstance(edit.op, str) or not edit.op:
        return f"op must be a non-empty string, found {edit.op!r}"
    if not isinstance(edit.args, Mapping) or not all(isinstance(k, str) for k in edit.args):
        return "args must be an object with string keys"
    try:
        json.dumps(dict(edit.args), allow_nan=False)
    except (TypeError, ValueError) as err:
        return f"args must hold JSON values only ({err})"
    if not isinstance(edit.user, str) or not edit.user:
        return f"user must be a non-empty string, found {edit.user!r}"
    return time_problem(edit.time, "time")


def _segment_from(item: object, where: str, path: Path | str | None) -> Segment:
    keys = {"start_s", "end_s", "contact", "label", "source"}
    if not isinstance(item, dict):
        raise LabelFileError(f"{where} must be an object", path=path)
    if set(item) != keys:
        raise LabelFileError(
            f"{where} must have exactly the keys {', '.join(sorted(keys))}, "
            f"found {', '.join(sorted(item))}", path=path
        )
    for name in ("start_s", "end_s"):
        if not is_number(item[name]):
            raise LabelFileError(f"{where}.{name} must be a number, found {item[name]!r}",
                                 path=path)
    return Segment(float(item["start_s"]), float(item["end_s"]), item["contact"], item["label"],
                   item["source"])


def _edit_from(item: object, where: str, path: Path | str | None) -> Edit:
    keys = {"op", "args", "user", "time"}
    if not isinstance(item, dict) or set(item) != keys:
        raise LabelFileError(f"{where} must be an object with exactly the keys "
                             f"{', '.join(sorted(keys))}", path=path)
    if not isinstance(item["args"], dict):
        raise LabelFileError(f"{where}.args must be an object", path=path)
    return Edit(item["op"], item["args"], item["user"], item["time"])
