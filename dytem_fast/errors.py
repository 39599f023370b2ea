"""The one error type for bad input.

Every check on user input raises :class:`ValidationError` with a message that names the
key (or field), the offending value and the rule it breaks, so that a CLI user can fix
the file without reading code.
"""

from __future__ import annotations

import re

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def printable(text: object) -> str:
    """``text`` with control characters escaped (``\\n``, ``\\x1b``, ...), for printing
    free text from files (titles, names, paths): a newline in a title cannot forge a line
    of the output, nor an escape sequence recolour the terminal."""
    s = str(text)
    return _CONTROL.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), s) \
        if _CONTROL.search(s) else s


class ValidationError(ValueError):
    """Bad input: the message names the key, the value and the rule."""

    def __init__(self, key: str, value: object, rule: str):
        self.key = key
        self.value = value
        self.rule = rule
        super().__init__(printable(f"{key} = {value!r}: {rule}"))
