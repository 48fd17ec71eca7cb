"""The one exception type for bad input, shared by every layer.

A :class:`FieldError` names the field, the value and what is allowed, so that each front end
can put its own name on the field (the CLI maps field → flag in one table) without rewriting
messages.
"""

from __future__ import annotations


class FieldError(ValueError):
    """A bad value of a named field.

    Attributes
    ----------
    field : str
        The field's name, e.g. ``"dt"``.
    value : object
        The value given.
    why : str
        Why it is refused and what is allowed.
    owner : str
        The object the field belongs to (``"Scenario"``, ``"RunSpec"``), or "".
    """

    def __init__(self, field: str, value, why: str, owner: str = "") -> None:
        self.field, self.value, self.why, self.owner = field, value, why, owner
        super().__init__(f"{owner + '.' if owner else ''}{field}: {value!r}: {why}")
