"""The one error type for bad input.

Every check on user input raises :class:`ValidationError` with a message that names the
key (or field), the offending value and the rule it breaks, so that a CLI user can fix
the file without reading code.
"""

from __future__ import annotations


class ValidationError(ValueError):
    """Bad input: the message names the key, the value and the rule."""

    def __init__(self, key: str, value: object, rule: str):
        self.key = key
        self.value = value
        self.rule = rule
        super().__init__(f"{key} = {value!r}: {rule}")
