"""What tune's two front ends take from the user: keys and numbers.

The terminal UI of ``contact-viewer tune`` (``cli.tune_ui``) and the annotate page
(``annotate/static/page.js``, which the server sends the map: ``annotate.controller.page_keys``)
bind the same keys to the same commands: :data:`TUNE_KEYS` and :data:`NUDGE_KEYS` are the one
table both read. Each front end also has keys of its own, not tune commands:

* the terminal only (:data:`TERMINAL_KEYS`, and ``:`` for a command line); the page lists the
  intervals and its keys on itself;
* the page only, handled by its own scripts: the editing strip's view (``strip.js``: ``+``/``=``
  and ``-``/``_`` zoom, the arrows pan, ``0``/``Home`` the whole bag, ``Escape`` cancels a
  drag) and the dataset page's bag bar (``bag_bar.js``: ``n``/``p`` the next and previous bag,
  ``Escape`` back to the dataset). None of them is in the shared table.

Keys are named as a browser's ``KeyboardEvent.key`` names them (the character typed);
control keys as ``ctrl+<letter>``.

A command's numbers (``set PARAM VALUE``, ``goto T``; the page's JSON fields) are read by
:func:`finite_number`.
"""

from __future__ import annotations

import math

from contact_viewer.errors import ContactViewerError, ParameterError

#: The keys both front ends bind: key -> the tune command it runs (the command language of
#: ``cli.tune_commands.HELP``). ``relabel`` asks for the class: the terminal prompts for it,
#: the page takes its class menu's.
TUNE_KEYS: dict[str, str] = {
    "a": "step alpha_offset -1",
    "A": "step alpha_offset +1",
    "b": "step beta_factor -1",
    "B": "step beta_factor +1",
    "d": "step delta_min_s -1",
    "D": "step delta_min_s +1",
    "g": "step gamma_squeeze_s -1",
    "G": "step gamma_squeeze_s +1",
    "w": "step smoothing_s -1",
    "W": "step smoothing_s +1",
    "s": "split",
    "x": "delete",
    "m": "merge",
    "[": "start",
    "]": "end",
    "r": "relabel",
    "f": "flip",
    "u": "undo",
    "U": "redo",
    "ctrl+r": "redo",
    "S": "save",
}

#: The keys both front ends bind to move the time cursor: key -> seconds.
NUDGE_KEYS: dict[str, float] = {",": -0.1, ".": 0.1, "<": -1.0, ">": 1.0}

#: The keys only the terminal binds: key -> command (``:`` prompts for a command line).
TERMINAL_KEYS: dict[str, str] = {
    "i": "intervals",
    "?": "help",
    "h": "help",
    "q": "quit",
}


def finite_number(value: object, field: str | None = None, *,
                  error: type[ContactViewerError] = ParameterError) -> float:
    """``value`` as a float, refused unless it is a finite number.

    Args:
        value: a word of a typed command (text, ``field`` None), or the value of the JSON
            field ``field`` of a page's request (a number; text and booleans are refused).
        field: the request's field, for the message; None for a typed word.
        error: the error raised (the page's requests raise their own).

    Raises:
        ParameterError (or ``error``): a typed word: ``'x' is not a number`` or ``'inf' must
            be a finite number``; a field: ``'t' must be a finite number, not 'soon'``.
    """
    if field is not None:
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            raise error(f"{field!r} must be a finite number, not {value!r}")
        return float(value)
    try:
        number = float(str(value))
    except ValueError as err:
        raise error(f"{value!r} is not a number") from err
    if not math.isfinite(number):
        raise error(f"{value!r} must be a finite number")
    return number
