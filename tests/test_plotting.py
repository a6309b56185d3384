"""Figures keep their titles inside the canvas (a one-robot errors.png used to clip its title)."""

from __future__ import annotations

import numpy as np
import pytest

from activeslam.reporting import plotting

TITLE = (
    "estimation error and 3-sigma bounds (one noisy execution) | single_robot | cem | "
    "terminal_trace | joseph_ekf"
)


@pytest.mark.parametrize("robots", [1, 2])
def test_errors_title_fits_the_figure(tmp_path, monkeypatch, robots):
    seen = {}
    save = plotting._save

    def keep(fig, path):
        fig.canvas.draw()  # lay the figure out as savefig will
        seen["title"] = fig._suptitle.get_window_extent()
        seen["canvas"] = fig.bbox
        return save(fig, path)

    monkeypatch.setattr(plotting, "_save", keep)
    poses = np.zeros((11, robots, 3))
    path = plotting.plot_errors(
        tmp_path / "errors.png",
        np.arange(11.0),
        poses,
        poses + 0.01,
        np.full((11, robots, 3), 1e-4),
        TITLE,
    )
    assert path.is_file()
    title, canvas = seen["title"], seen["canvas"]
    assert canvas.x0 <= title.x0 and title.x1 <= canvas.x1
    assert canvas.y0 <= title.y0 and title.y1 <= canvas.y1
