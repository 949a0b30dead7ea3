"""The figure every flightctl plot returns: a matplotlib ``Figure`` that needs no pyplot.

It draws on its own Agg canvas, so making and saving it works without a display, and the
user's backend and pyplot's list of open figures are left as they were (nothing to close). It
shows itself in a notebook: as the last expression of a cell, or through ``display(fig)``,
Jupyter renders its PNG (``_repr_png_``), whether or not ``%matplotlib inline`` is on and
whether or not pyplot was ever imported. ``png()`` gives the same bytes for a file.

A base module (the league's and the tuner's figures use it too): it imports nothing from
flightctl, and matplotlib only when ``Figure`` is first used.
"""

from __future__ import annotations

import io

DPI = 110
"""resolution of PNG output [dots per inch]"""


def _figure_class():
    # matplotlib takes ~0.5 s to import: the class is made when first asked for (module
    # __getattr__), so the modules that draw can import this one at their top for free.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MatplotlibFigure

    class Figure(MatplotlibFigure):
        """A ``matplotlib.figure.Figure`` on its own Agg canvas that displays inline in Jupyter.

        Everything of matplotlib's ``Figure`` works (``fig.axes``, ``fig.savefig(...)``,
        ``fig.suptitle(...)``); ``png()`` is the figure as PNG bytes."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            FigureCanvasAgg(self)

        def png(self, dpi: float = DPI) -> bytes:
            """The figure as PNG bytes (for ``flightctl.io.write_atomic``)."""
            return png_bytes(self, dpi)

        def _repr_png_(self) -> bytes:
            return self.png()

    Figure.__module__ = __name__
    Figure.__qualname__ = "Figure"
    return Figure


def __getattr__(name: str):
    if name == "Figure":
        cls = globals()["Figure"] = _figure_class()
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def png_bytes(fig, dpi: float = DPI) -> bytes:
    """PNG bytes of a matplotlib figure (any figure, a pyplot one too, which stays open)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


__all__ = ["DPI", "Figure", "png_bytes"]  # noqa: F822 (Figure: made by __getattr__)
