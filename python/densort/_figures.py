"""Figures without pyplot, for every module that draws (matplotlib is imported when one is made).

matplotlib.figure.Figure objects draw and save with no backend, so plotting neither picks
nor changes the process's backend (a notebook's stays its own; nothing is left open to close)."""

from __future__ import annotations

__all__ = ["figures"]


def figures():
    """An object with pyplot's ``subplots(...)`` and ``close(fig)`` over Figure objects."""
    from matplotlib.figure import Figure

    class _Figures:
        @staticmethod
        def subplots(*args, figsize=None, **kwargs):
            fig = Figure(figsize=figsize)
            return fig, fig.subplots(*args, **kwargs)

        @staticmethod
        def close(fig):
            pass

    return _Figures
