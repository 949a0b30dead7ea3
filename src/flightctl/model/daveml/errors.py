"""The one error of the DAVE-ML reader: one line naming the file, the element and the fault."""

from __future__ import annotations


class DaveMLError(ValueError):
    """A malformed or unsupported DAVE-ML file: ``"{where}: {what}"`` on one line, where
    ``where`` names the file and the element (``F16_aero.dml: <function name='Basic CX'>``)."""

    def __init__(self, where: str, what: str):
        self.where = where
        """the file and the element at fault"""
        self.what = what
        """what is wrong (and, where it helps, how to fix it)"""
        super().__init__(f"{where}: {' '.join(what.split())}")


def local(tag) -> str:
    """An element's tag without its XML namespace (DAVE-ML and MathML files use several)."""
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""
