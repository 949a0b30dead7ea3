"""Published F-16 data files, each naming its sources (see the ``sources`` fields)."""

from __future__ import annotations

import json
from functools import cache
from importlib import resources


@cache
def load(name: str) -> dict:
    """Return the parsed JSON data file ``name`` (for example ``"morelli_1998"``)."""
    text = resources.files(__package__).joinpath(f"{name}.json").read_text(encoding="utf-8")
    return json.loads(text)
