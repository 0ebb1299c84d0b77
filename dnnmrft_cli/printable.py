r"""Text from a log made safe to show: every control character written as its escape.

A log names its topics, columns and fields as its writer chose, and its bytes reach the
messages and tables the package prints. A terminal obeys the control characters among
them: ESC starts an escape sequence (colours, cursor moves, a new window title), BEL
rings, a carriage return overwrites the line, and a bidirectional control such as the
right-to-left override U+202E shows the text after it reversed (``roll\u202eyaw`` would
read as another name). :func:`printable` writes each of them as a Python escape, so what
is shown is what the log holds, on one line:

* C0 and C1 controls and DEL (Unicode category ``Cc``): ``\t``, ``\n``, ``\r`` as such,
  the others as ``\xNN`` (``\x1b``, ``\x07``, ``\x9b``);
* format characters (``Cf``: the bidirectional controls U+202A..U+202E and
  U+2066..U+2069, the marks U+200E/U+200F/U+061C, zero-width characters, the BOM),
  the line and paragraph separators U+2028/U+2029 (``Zl``, ``Zp``), and lone surrogates
  (``Cs``: undecodable bytes kept by ``surrogateescape``) as ``\uNNNN`` (``\UNNNNNNNN``
  beyond U+FFFF).

Everything else, letters of any script included, is kept; a backslash is kept as it is
(a Windows path stays readable), so a name that holds the four characters ``\x1b`` and
one that holds ESC are shown alike. Rich markup is a separate matter: the command line
escapes it where it prints through Rich (``rich.markup.escape(printable(text))``).

>>> printable("roll\x1b[2J")
'roll\\x1b[2J'
>>> printable("pitch\u202eyaw\a")
'pitch\\u202eyaw\\x07'
>>> printable("Höhe, 高度")
'Höhe, 高度'
"""

from __future__ import annotations

import unicodedata

__all__ = ["printable"]

#: The Unicode categories written as escapes (see the module docstring).
ESCAPED_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})
_SHORT = {"\t": "\\t", "\n": "\\n", "\r": "\\r"}


def _escape(char: str) -> str:
    if unicodedata.category(char) not in ESCAPED_CATEGORIES:
        return char
    if char in _SHORT:
        return _SHORT[char]
    code = ord(char)
    if code < 0x100:
        return f"\\x{code:02x}"
    return f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"


def printable(text: object) -> str:
    """``str(text)`` with every control, format and separator character escaped."""
    shown = str(text)
    if shown.isprintable():  # the common case: nothing to escape (one C-speed scan)
        return shown
    return "".join(map(_escape, shown))
