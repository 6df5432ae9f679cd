"""Named fields read straight from serialized ROS messages, led by their definitions.

:mod:`.raw` parses a few fixed layouts by hand; this module reads any message whose
definition rosbags knows (``Typestore.fielddefs``): :class:`FieldReader` compiles, once per
type, the steps that walk a ROS 1 or little-endian CDR payload up to the last field asked
for, and per message reads the fields asked for and skips the rest. A numeric array comes
back as the bytes of its elements (a memoryview into the payload: no copy, no per-element
Python), so audio samples go to ``np.frombuffer`` as they are. Anything it cannot walk
(big-endian CDR, ``wstring``) gives None, and the caller deserializes with rosbags instead.
tests/streams/test_rawmsg.py checks it against rosbags' ``deserialize``.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["FieldReader", "Unreadable"]

#: Primitive types: (struct code, size in bytes).
_PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1), "int8": ("b", 1), "uint8": ("B", 1), "byte": ("B", 1), "char": ("B", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
_U32 = struct.Struct("<I")
_CDR_LE = (b"\x00\x01", b"\x00\x03")  # CDR_LE and PL_CDR_LE encapsulation ids


class Unreadable(Exception):  # noqa: N818 - an internal signal, not an error users see
    """The definition holds something these steps cannot walk (the caller deserializes)."""


@dataclass(frozen=True)
class _Step:
    """One field: ``kind`` prim (a primitive), string, seq (u32 count + primitives), array
    (fixed count of primitives), msgs (u32 count + nested messages), or fixed (a fixed count
    of nested messages); ``path`` set when the field is wanted."""

    kind: str
    path: str | None
    code: str = ""
    size: int = 0
    count: int = 0
    sub: tuple[_Step, ...] = ()


class FieldReader:
    """Reads the fields ``paths`` (dotted, e.g. ``header.stamp.sec``) of ``msgtype``.

    Args:
        msgtype: rosbags type name.
        defs: rosbags' ``fielddefs``.
        paths: the fields wanted: primitives and strings come back as values, arrays of
            primitives as a memoryview of their little-endian element bytes.
        is2: CDR (ROS 2) instead of ROS 1 serialization.

    Raises:
        Unreadable: the definition cannot be walked (unknown type, ``wstring``).
    """

    def __init__(self, msgtype: str, defs: Mapping[str, tuple[Any, Any]],
                 paths: Sequence[str], is2: bool) -> None:
        self.is2 = is2
        self.paths = tuple(paths)
        steps, found = self._compile(msgtype, defs, "", set(self.paths), 0)
        if found != set(self.paths):
            raise Unreadable(f"{msgtype} has no field {', '.join(sorted(set(self.paths) - found))}")
        self.steps = steps

    def _compile(self, msgtype: str, defs: Mapping[str, tuple[Any, Any]], prefix: str,
                 wanted: set[str], depth: int) -> tuple[tuple[_Step, ...], set[str]]:
        if msgtype not in defs or depth > 8:
            raise Unreadable(f"no definition of {msgtype}")
        steps: list[_Step] = []
        found: set[str] = set()
        for name, node in defs[msgtype][1]:
            path = prefix + name
            kind, detail = int(node[0]), node[1]
            want = path if path in wanted else None
            if kind == 1:
                steps.append(self._base(str(detail[0]), want))
            elif kind == 2:
                sub, got = self._compile(str(detail), defs, path + ".", wanted, depth + 1)
                steps.extend(sub)
                found |= got
            else:
                (sub_kind, sub_detail), count = detail
                if int(sub_kind) == 2:
                    sub, _ = self._compile(str(sub_detail), defs, "", set(), depth + 1)
                    steps.append(_Step("fixed" if kind == 3 else "msgs", None, count=count, sub=sub))
                else:
                    prim = str(sub_detail[0])
                    if prim not in _PRIMITIVES:
                        raise Unreadable(f"{path}: arrays of {prim}")
                    code, size = _PRIMITIVES[prim]
                    steps.append(_Step("array" if kind == 3 else "seq", want, code, size, count))
            if want is not None:
                found.add(path)
        # Nothing after the last wanted field needs walking.
        last = max((i for i, s in enumerate(steps) if s.path is not None), default=-1)
        return tuple(steps if depth else steps[: last + 1]), found

    @staticmethod
    def _base(prim: str, want: str | None) -> _Step:
        if prim == "string":
            return _Step("string", want)
        if prim not in _PRIMITIVES:
            raise Unreadable(f"fields of type {prim}")
        code, size = _PRIMITIVES[prim]
        return _Step("prim", want, code, size)

    def read(self, raw: bytes | memoryview) -> dict[str, Any] | None:
        """The wanted fields of one serialized message, or None when the payload cannot be
        walked (big-endian CDR, or it ends early)."""
        view = memoryview(raw)
        if self.is2 and bytes(view[:2]) not in _CDR_LE:
            return None
        out: dict[str, Any] = {}
        try:
            end = self._walk(view, self.steps, 4 if self.is2 else 0, out)
        except (struct.error, IndexError, ValueError):
            return None
        return out if end <= len(view) else None

    def _align(self, pos: int, size: int) -> int:
        # CDR aligns a primitive to its size, counted from after the 4-byte encapsulation.
        return pos + (-(pos - 4) % size) if self.is2 and size > 1 else pos

    def _walk(self, view: memoryview, steps: tuple[_Step, ...], pos: int,
              out: dict[str, Any]) -> int:
        for step in steps:
            kind = step.kind
            if kind == "prim":
                pos = self._align(pos, step.size)
                if step.path is not None:
                    out[step.path] = struct.unpack_from("<" + step.code, view, pos)[0]
                pos += step.size
            elif kind == "string":
                pos = self._align(pos, 4)
                (n,) = _U32.unpack_from(view, pos)
                if step.path is not None:
                    text = bytes(view[pos + 4 : pos + 4 + n])
                    out[step.path] = (text[:-1] if self.is2 and text.endswith(b"\0")
                                      else text).decode("utf-8", "replace")
                pos += 4 + n
            elif kind in ("seq", "array"):
                n = step.count
                if kind == "seq":
                    pos = self._align(pos, 4)
                    (n,) = _U32.unpack_from(view, pos)
                    pos += 4
                pos = self._align(pos, step.size)
                end = pos + n * step.size
                if end > len(view):
                    raise ValueError("array runs past the payload")
                if step.path is not None:
                    out[step.path] = view[pos:end]
                pos = end
            else:
                n = step.count
                if kind == "msgs":
                    pos = self._align(pos, 4)
                    (n,) = _U32.unpack_from(view, pos)
                    pos += 4
                for _ in range(n):
                    pos = self._walk(view, step.sub, pos, out)
        return pos
