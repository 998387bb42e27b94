"""Recorded episodes from Python: the 3D replay page inline in Jupyter, renders to GIF/PNG/MP4."""

from __future__ import annotations

import html
import os
import pathlib
from typing import Optional

from . import _limbs


class Recording:
    """A recorded episode on disk (``.json`` or ``.json.gz``, as ``limbs record`` and
    ``model.record(...)`` write it). In Jupyter it displays as the self-contained 3D replay
    page (the page ``limbs replay`` writes: three.js inlined, no network), in an iframe."""

    #: Height of the inline replay, CSS pixels.
    height: int = 520

    def __init__(self, path: "os.PathLike[str] | str") -> None:
        self.path = pathlib.Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no recording at `{self.path}`")

    def html(self) -> str:
        """The replay page, as ``limbs replay`` writes it."""
        return _limbs.replay_html(str(self.path))

    def save_html(self, out: "os.PathLike[str] | str") -> pathlib.Path:
        """Writes the replay page to ``out`` (``.html``); returns its path."""
        out = pathlib.Path(out)
        out.write_text(self.html(), encoding="utf-8")
        return out

    def _repr_html_(self) -> str:
        # srcdoc keeps the page self-contained in the notebook (no file server, no network).
        return (
            f'<iframe srcdoc="{html.escape(self.html(), quote=True)}" '
            f'style="width:100%;height:{self.height}px;border:0" '
            f'title="limbs replay: {html.escape(self.path.name)}"></iframe>'
        )

    def display(self) -> None:
        """Shows the replay in the current notebook cell (IPython's display)."""
        from IPython.display import HTML, display  # only where IPython runs

        display(HTML(self._repr_html_()))

    def render(
        self,
        out: "os.PathLike[str] | str",
        *,
        width: int = 480,
        height: int = 360,
        supersample: int = 2,
        start: int = 0,
        end: Optional[int] = None,
        every: int = 2,
    ) -> pathlib.Path:
        """Renders the episode with the software renderer and a following camera, as
        ``limbs render`` does: ``.gif`` (animated), ``.png`` (the frame ``start``) or ``.mp4``
        (through ffmpeg). Sizes in pixels. Returns ``out``."""
        _limbs.render(str(self.path), os.fspath(out), width, height, supersample, start, end, every)
        return pathlib.Path(out)

    def __repr__(self) -> str:
        return f"Recording({str(self.path)!r})"
