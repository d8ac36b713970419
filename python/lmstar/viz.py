"""``lmstar viz``: an animated SVG (SMIL) of a solution on its map, and optionally a GIF.

The SVG draws the blocked cells, each agent's goal (a square outlined in the agent's colour)
and each agent as a numbered disc (``<g class="agent">``) moved by one ``<animateTransform>``
with one key frame per time step; a bar along the bottom shows the time. Cells are
``(row, col)``: row ``r``, column ``c`` is drawn at ``x = c``, ``y = r``.
"""

from __future__ import annotations

import colorsys
from pathlib import Path
from typing import Any, List, Sequence, Tuple, Union
from xml.sax.saxutils import escape

import numpy as np
import numpy.typing as npt

__all__ = ["agent_colour", "svg_animation", "write_gif", "write_svg"]

Cell = Tuple[int, int]
_CELL = 20  # pixels per grid cell
_BAR = 14  # height of the time bar


def agent_colour(i: int) -> str:
    """A distinct, deterministic colour for agent ``i`` (golden-ratio hues), as ``#rrggbb``."""
    r, g, b = colorsys.hsv_to_rgb((i * 0.618033988749895) % 1.0, 0.75, 0.85)
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"


def _padded(paths: Sequence[Sequence[Cell]]) -> List[List[Cell]]:
    steps = max(len(p) for p in paths)
    return [[tuple(map(int, p[min(t, len(p) - 1)])) for t in range(steps)] for p in paths]  # type: ignore[misc]


def _blocked_runs(grid: npt.NDArray[np.bool_]) -> List[Tuple[int, int, int]]:
    """Horizontal runs ``(row, first col, length)`` of blocked cells (fewer SVG elements)."""
    runs = []
    for r in range(grid.shape[0]):
        c = 0
        while c < grid.shape[1]:
            if not grid[r, c]:
                start = c
                while c < grid.shape[1] and not grid[r, c]:
                    c += 1
                runs.append((r, start, c - start))
            else:
                c += 1
    return runs


def svg_animation(grid: npt.NDArray[np.bool_], starts: Sequence[Cell], goals: Sequence[Cell],
                  paths: Sequence[Sequence[Cell]], *, step_time: float = 0.4, title: str = "") -> str:
    """The SVG text of the animation: one key frame per time step of the (padded) paths.

    ``grid`` is ``(H, W)`` bool, ``True`` = free; ``starts``, ``goals`` and ``paths`` are
    ``(row, col)``. Agents whose path ends early stay on their last cell.
    """
    if len(paths) != len(goals) or len(starts) != len(goals) or not paths or any(len(p) == 0 for p in paths):
        raise ValueError("svg_animation needs one non-empty path per agent")
    h, w = grid.shape
    padded = _padded(paths)
    steps = len(padded[0])
    dur = max(steps - 1, 1) * step_time
    key_times = "0" if steps == 1 else ";".join(f"{t / (steps - 1):.6g}" for t in range(steps))
    calc = "discrete" if steps == 1 else "linear"
    width, height = w * _CELL, h * _CELL + _BAR
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" data-steps="{steps}" data-agents="{len(paths)}">',
           f"<title>{escape(title or 'lmstar solution')}: {len(paths)} agents, {steps} time steps</title>",
           f'<rect class="free" x="0" y="0" width="{width}" height="{h * _CELL}" fill="#ffffff"/>',
           '<g class="blocked" fill="#404040">']
    for r, c, n in _blocked_runs(grid):
        out.append(f'<rect x="{c * _CELL}" y="{r * _CELL}" width="{n * _CELL}" height="{_CELL}"/>')
    out += ["</g>", '<g class="goals" fill="none" stroke-width="2">']
    for i, (gr, gc) in enumerate(goals):
        out.append(f'<rect class="goal" data-agent="{i}" x="{gc * _CELL + 3}" y="{gr * _CELL + 3}" '
                   f'width="{_CELL - 6}" height="{_CELL - 6}" stroke="{agent_colour(i)}"/>')
    out += ["</g>", '<g class="agents" font-family="sans-serif" font-size="9" text-anchor="middle">']
    for i, path in enumerate(padded):
        values = ";".join(f"{c * _CELL + _CELL / 2:g} {r * _CELL + _CELL / 2:g}" for r, c in path)
        r0, c0 = path[0]
        out += [f'<g class="agent" data-agent="{i}" transform="translate({c0 * _CELL + _CELL / 2:g} '
                f'{r0 * _CELL + _CELL / 2:g})">',
                f'<circle r="{_CELL * 0.4:g}" fill="{agent_colour(i)}" stroke="#000000" stroke-width="0.5"/>',
                f'<text y="3" fill="#ffffff">{i}</text>',
                f'<animateTransform attributeName="transform" type="translate" values="{values}" '
                f'keyTimes="{key_times}" calcMode="{calc}" dur="{dur:g}s" repeatCount="indefinite"/>',
                "</g>"]
    out += ["</g>",
            f'<rect class="time" x="0" y="{h * _CELL + 3}" width="0" height="{_BAR - 6}" fill="#3070b0">',
            f'<animate attributeName="width" values="{";".join(f"{width * t / max(steps - 1, 1):g}" for t in range(steps))}" '
            f'keyTimes="{key_times}" calcMode="{calc}" dur="{dur:g}s" repeatCount="indefinite"/>',
            "</rect>", "</svg>"]
    return "\n".join(out) + "\n"


def write_svg(path: Union[str, Path], grid: npt.NDArray[np.bool_], starts: Sequence[Cell], goals: Sequence[Cell],
              paths: Sequence[Sequence[Cell]], *, step_time: float = 0.4, title: str = "") -> int:
    """Writes :func:`svg_animation` to ``path`` (atomically); returns the number of frames."""
    text = svg_animation(grid, starts, goals, paths, step_time=step_time, title=title)
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(p)
    return max(len(q) for q in paths)


def write_gif(path: Union[str, Path], grid: npt.NDArray[np.bool_], goals: Sequence[Cell],
              paths: Sequence[Sequence[Cell]], *, step_time: float = 0.4) -> int:
    """Writes a GIF, one frame per time step (matplotlib + Pillow); returns the frame count."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    padded = _padded(paths)
    steps = len(padded[0])
    h, w = grid.shape
    colours = [agent_colour(i) for i in range(len(padded))]
    fig, ax = plt.subplots(figsize=(max(3.0, w / 8), max(3.0, h / 8)), dpi=80)
    ax.imshow(np.where(grid, 1.0, 0.25), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    ax.scatter([c for _, c in goals], [r for r, _ in goals], marker="s", s=30, facecolors="none", edgecolors=colours)
    dots = ax.scatter([p[0][1] for p in padded], [p[0][0] for p in padded], s=30, c=colours)
    label = ax.set_title(f"t = 0 / {steps - 1}")
    ax.set_xticks([])
    ax.set_yticks([])

    def frame(t: int) -> Any:
        dots.set_offsets([(p[t][1], p[t][0]) for p in padded])
        label.set_text(f"t = {t} / {steps - 1}")
        return dots, label

    anim = FuncAnimation(fig, frame, frames=steps, blit=False)
    anim.save(str(path), writer=PillowWriter(fps=max(1, round(1.0 / step_time))))
    plt.close(fig)
    return steps
