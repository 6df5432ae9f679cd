"""Label intervals and files as other tools write them, for the label-format tests: the
planted intervals, a Hypothesis strategy of interval lists, TextGrids as Praat saves them and
an Audacity label track as Audacity exports it."""

from __future__ import annotations

from hypothesis import strategies as st

from contact_viewer.segments.segment import Segment

SEGS = (
    Segment(0.0, 1.5, False, "ambient"),
    Segment(1.5, 4.25, True, "leaf"),
    Segment(5.0, 6.0, False, "ambient", "manual"),
    Segment(6.0, 9.123457, True, "leaf", "manual"),
)


def same_intervals(a: tuple[Segment, ...], b: tuple[Segment, ...]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert abs(x.start_s - y.start_s) <= 1e-6
        assert abs(x.end_s - y.end_s) <= 1e-6
        assert (x.label, x.contact) == (y.label, y.contact)


@st.composite
def intervals(draw: st.DrawFn) -> tuple[Segment, ...]:
    n = draw(st.integers(0, 12))
    points = sorted(draw(st.lists(st.floats(0, 3600, allow_nan=False), min_size=2 * n,
                                  max_size=2 * n, unique=True)))
    out: list[Segment] = []
    # Intervals apart, touching, or a hair apart (a gap under the formats' 1 µs resolution,
    # as float noise in computed times makes).
    spacing = draw(st.sampled_from(["apart", "touching", "hair"]))
    for i in range(n):
        start, end = points[2 * i], points[2 * i + 1]
        if spacing == "touching" and out:
            start = out[-1].end_s
        elif spacing == "hair" and out:
            start = out[-1].end_s + draw(st.floats(1e-9, 2e-6))
        if end - start < 1e-5:  # below the formats' microsecond resolution
            continue
        label = draw(st.sampled_from(["leaf", "twig", "trunk", "ambient", "unknown", 'a "q"',
                                      "with space", "virgule,comma"]))
        out.append(Segment(start, end, label != "ambient", label,
                           draw(st.sampled_from(["auto", "manual"]))))
    return tuple(out)


#: What Praat's "Save as text file" writes for a TextGrid with a point tier "bell" and an
#: interval tier "contact" (Praat's long text format: a value line ends in a space), and
#: what "Save as short text file" writes for it. Praat prints times with %.15g, or %.17g
#: where 15 digits do not give the number back. (A string a line: the trailing spaces are
#: Praat's.)
PRAAT_LONG = "\n".join((
    'File type = "ooTextFile"',
    'Object class = "TextGrid"',
    "",
    "xmin = 0 ",
    "xmax = 4.5 ",
    "tiers? <exists> ",
    "size = 2 ",
    "item []: ",
    "    item [1]:",
    '        class = "TextTier" ',
    '        name = "bell" ',
    "        xmin = 0 ",
    "        xmax = 4.5 ",
    "        points: size = 1 ",
    "        points [1]:",
    "            number = 0.9 ",
    '            mark = "ding" ',
    "    item [2]:",
    '        class = "IntervalTier" ',
    '        name = "contact" ',
    "        xmin = 0 ",
    "        xmax = 4.5 ",
    "        intervals: size = 5 ",
    "        intervals [1]:",
    "            xmin = 0 ",
    "            xmax = 0.7 ",
    '            text = "" ',
    "        intervals [2]:",
    "            xmin = 0.7 ",
    "            xmax = 1.2345678901234567 ",
    '            text = "écorce" ',
    "        intervals [3]:",
    "            xmin = 1.2345678901234567 ",
    "            xmax = 2.5 ",
    '            text = "" ',
    "        intervals [4]:",
    "            xmin = 2.5 ",
    "            xmax = 3.1 ",
    '            text = "say ""leaf"" 枝" ',
    "        intervals [5]:",
    "            xmin = 3.1 ",
    "            xmax = 4.5 ",
    '            text = "twig" ',
)) + "\n"


PRAAT_SHORT_UNICODE = '''File type = "ooTextFile"
Object class = "TextGrid"

0
4.5
<exists>
2
"TextTier"
"bell"
0
4.5
1
0.9
"ding"
"IntervalTier"
"contact"
0
4.5
5
0
0.7
""
0.7
1.2345678901234567
"écorce"
1.2345678901234567
2.5
""
2.5
3.1
"say ""leaf"" 枝"
3.1
4.5
"twig"
'''


#: The intervals planted in both files (times to the formats' 1 µs).
PRAAT_INTERVALS = [(0.7, 1.234568, "écorce"), (2.5, 3.1, 'say "leaf" 枝'), (3.1, 4.5, "twig")]


def as_praat_writes(text: str, *, windows: bool) -> bytes:
    """Praat's bytes for a text file with non-ASCII characters: a byte-order mark, then
    UTF-16 big-endian; on Windows every newline is CR LF (melder_writetext.cpp)."""
    if windows:
        text = text.replace("\n", "\r\n")
    return b"\xfe\xff" + text.encode("utf-16-be")


#: An Audacity label track as Audacity exports it: 6-decimal times, a spectral-selection line
#: ("\\", tab, low and high frequency) after each label that has one, a point label (start ==
#: end), UTF-8 text.
AUDACITY_TRACK = (
    "0.500000\t1.250000\tleaf\n"
    "\\\t0.000000\t22050.000000\n"
    "2.000000\t2.000000\tslip\n"
    "3.000000\t4.500000\tfeuille é\n"
    "\\\t120.500000\t5000.000000\n"
    "6.250000\t6.250000\tend\n"
    "7.000000\t8.000000\tnon-contact\n"
)
