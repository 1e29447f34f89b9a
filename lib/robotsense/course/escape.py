"""Show names and ids from hand-ins on a terminal without letting them act on it.

A file name from a student's hand-in (a zip member, a file in ``submitted/``) or a string
that reached a table may hold anything: bytes that are not UTF-8 (Python keeps them as
"surrogate escapes", which ``print`` cannot encode), terminal escape sequences (``ESC [ 2 J``
clears the screen, others rewrite earlier lines), carriage returns that overwrite a line,
right-to-left overrides that reverse what follows. :func:`printable` turns every such
character into a visible escape, keeps every other character (letters of any script
included) and shortens very long strings.
"""

from __future__ import annotations

import re
import unicodedata

#: Unicode categories shown as escapes: controls, format characters (bidi overrides,
#: zero-width joiners), surrogates, private use, unassigned, line and paragraph separators.
_HIDDEN = {"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"}
#: Strings longer than this are cut (with a note of how much was left out).
MAX_SHOWN = 200


def _escape(ch: str) -> str:
    code = ord(ch)
    if 0xDC80 <= code <= 0xDCFF:  # a byte that was not UTF-8 (surrogateescape)
        return f"\\x{code - 0xDC00:02x}"
    if code <= 0xFF:
        return f"\\x{code:02x}"
    if code <= 0xFFFF:
        return f"\\u{code:04x}"
    return f"\\U{code:08x}"


def printable(text: object, limit: int = MAX_SHOWN) -> str:
    """``text`` with every control, format or undecodable character as a visible escape.

    Parameters
    ----------
    text : object
        Usually a str (a file name, a student id, a note); anything else is shown by
        ``str``. Bytes are decoded as UTF-8 with surrogate escapes first.
    limit : int
        At most this many characters of ``text`` are shown; the rest is replaced by
        ``"... (N more characters)"``.

    Returns
    -------
    str
        Safe to print and to encode as UTF-8: ``"a\\x1b[2Jb"`` becomes ``a\\x1b[2Jb`` with a
        literal backslash, ``"\\udcff"`` (the byte 0xff of a name) becomes ``\\xff``.

    Examples
    --------
    >>> printable("s1\\x1b[2J.ipynb")
    's1\\\\x1b[2J.ipynb'
    >>> printable("caf\\u00e9")
    'café'
    """
    if limit < 1:
        raise ValueError(f"limit must be >= 1, got {limit!r}")
    if isinstance(text, bytes):
        text = text.decode("utf-8", "surrogateescape")
    elif not isinstance(text, str):
        text = str(text)
    more = len(text) - limit
    if more > 0:
        text = text[:limit]
    out = [_escape(ch) if unicodedata.category(ch) in _HIDDEN else ch for ch in text]
    shown = "".join(out)
    return shown + (f"... ({more} more characters)" if more > 0 else "")


#: A lone surrogate (half of a UTF-16 pair), which no UTF-8 file can store.
_LONE_SURROGATE = re.compile("[\ud800-\udfff]")


def writable(text: str) -> str:
    """``text`` with every lone surrogate replaced by U+FFFD, so that it can be written
    as UTF-8 (a notebook, a message from the kernel); other characters are kept."""
    return _LONE_SURROGATE.sub("\ufffd", text)
