"""Optional dependencies: a one-line error naming the pip extra when one is missing.

The core package (simulation, trim, the CLI) needs none of them. Campaigns need the ``campaign``
extra (pandas, pyarrow; dask[distributed] for the Dask backend), the linear-systems helpers the
``control`` extra. A module that uses one imports it inside the function that needs it, after
``require``. A base module: it imports nothing from flightctl.
"""

from __future__ import annotations

from importlib import import_module


def missing(*modules: str) -> list[str]:
    """The ``modules`` (import names, such as "pyarrow" or "dask.distributed") that do not
    import."""
    out = []
    for name in modules:
        try:
            import_module(name)
        except ModuleNotFoundError:
            out.append(name)
    return out


def require(*modules: str, extra: str = "campaign", purpose: str = "campaigns") -> None:
    """Raise a one-line ``ValueError`` unless every module of ``modules`` imports::

    pandas and pyarrow are not installed (needed for campaigns: the optional 'campaign'
    extra): pip install 'flightctl[campaign]'
    """
    absent = missing(*modules)
    if absent:
        verb = "is" if len(absent) == 1 else "are"
        raise ValueError(
            f"{' and '.join(absent)} {verb} not installed (needed for {purpose}: the optional "
            f"'{extra}' extra): pip install 'flightctl[{extra}]'"
        )


__all__ = ["missing", "require"]
