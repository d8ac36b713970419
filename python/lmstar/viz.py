"""``lmstar viz``: an animated SVG (SMIL) of a solution on its map, and optionally a GIF.

The SVG draws the blocked cells, each agent's goal (a square outlined in the agent's colour,
with its id), optionally each agent's whole path as a faint trail, and each agent as a numbered
disc (``<g class="agent">``) moved by one ``<animateTransform>`` with one key frame per time
step; below the map a bar and a counter (``t = 3 / 41``) show the time. The M* layer (from a
``SolveResult``: ``coupled`` and ``conflict_cells``) rings the agents M* had coupled at each time
step in red and crosses out the cells where the search found conflicts. The GIF shows the same
(ids on the agents and the goals, the time in the title), scaled to the map. Colours stay
distinct for many agents (golden-ratio hues over three brightness levels), and every agent
carries its id. Cells are ``(row, col)``: row ``r``, column ``c`` is drawn at ``x = c``, ``y = r``.
"""

from __future__ import annotations

import colorsys
from pathlib import Path
from typing import Any, List, Optional, Sequence, Set, Tuple, Union
from xml.sax.saxutils import escape

import numpy as np
import numpy.typing as npt

__all__ = ["agent_colour", "svg_animation", "text_colour", "write_gif", "write_svg"]

Cell = Tuple[int, int]
_CELL = 20  # pixels per grid cell
_BAR = 18  # height of the time bar and counter


def agent_colour(i: int) -> str:
    """A distinct, deterministic colour for agent ``i``, as ``#rrggbb``: golden-ratio hues,
    cycling through three saturation / brightness levels so that neighbours in id and agents
    far apart in id both differ."""
    level = i % 3
    r, g, b = colorsys.hsv_to_rgb((i * 0.618033988749895) % 1.0, (0.85, 0.55, 0.95)[level], (0.85, 0.95, 0.6)[level])
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"


def text_colour(colour: str) -> str:
    """Black or white, whichever reads better on ``colour`` (``#rrggbb``)."""
    r, g, b = (int(colour[k:k + 2], 16) / 255.0 for k in (1, 3, 5))
    return "#000000" if 0.299 * r + 0.587 * g + 0.114 * b > 0.6 else "#ffffff"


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


def _coupled_sets(coupled: Optional[Sequence[Sequence[int]]], steps: int, agents: int) -> List[Set[int]]:
    """``coupled`` (per time step, the agents M* had coupled) checked and padded to ``steps``."""
    if coupled is None:
        return [set() for _ in range(steps)]
    if len(coupled) > steps or any(not 0 <= int(a) < agents for c in coupled for a in c):
        raise ValueError(f"coupled must list at most {steps} time steps of agent ids 0..{agents - 1}")
    sets = [{int(a) for a in c} for c in coupled]
    return sets + [set() for _ in range(steps - len(sets))]


def _conflict_opacity(conflicts: Sequence[Tuple[int, int, int]]) -> List[float]:
    """Per conflict cell ``(row, col, count)``: its marker's opacity, 0.25 to 1 with the count."""
    most = max(n for _, _, n in conflicts)
    return [0.25 + 0.75 * n / most for _, _, n in conflicts]


def svg_animation(grid: npt.NDArray[np.bool_], starts: Sequence[Cell], goals: Sequence[Cell],
                  paths: Sequence[Sequence[Cell]], *, step_time: float = 0.4, title: str = "",
                  trails: bool = False, coupled: Optional[Sequence[Sequence[int]]] = None,
                  conflicts: Optional[Sequence[Tuple[int, int, int]]] = None) -> str:
    """The SVG text of the animation: one key frame per time step of the (padded) paths.

    ``grid`` is ``(H, W)`` bool, ``True`` = free; ``starts``, ``goals`` and ``paths`` are
    ``(row, col)``. Agents whose path ends early stay on their last cell. ``trails`` draws each
    agent's whole path as a faint line in its colour.

    The M* layer: ``coupled`` (``SolveResult.coupled``: per time step, the agents in the collision
    set of the search node) rings each coupled agent in red while it is coupled and the counter
    says how many are; ``conflicts`` (``SolveResult.conflict_cells``: ``(row, col, count)``)
    marks the cells where the search found conflicts, darker where it found more.
    """
    if len(paths) != len(goals) or len(starts) != len(goals) or not paths or any(len(p) == 0 for p in paths):
        raise ValueError("svg_animation needs one non-empty path per agent")
    h, w = grid.shape
    padded = _padded(paths)
    steps = len(padded[0])
    sets = _coupled_sets(coupled, steps, len(padded))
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
        out.append(f'<rect class="goal" data-agent="{i}" x="{gc * _CELL + 2}" y="{gr * _CELL + 2}" '
                   f'width="{_CELL - 4}" height="{_CELL - 4}" stroke="{agent_colour(i)}"/>')
    out += ["</g>", '<g class="goal-ids" font-family="sans-serif" font-size="7" text-anchor="middle" fill="#606060">']
    for i, (gr, gc) in enumerate(goals):
        out.append(f'<text x="{gc * _CELL + _CELL / 2:g}" y="{gr * _CELL + _CELL / 2 + 2.5:g}">{i}</text>')
    out.append("</g>")
    if conflicts:
        out.append('<g class="conflicts" stroke="#d02020" stroke-width="1.5">')
        for (r, c, n), opacity in zip(conflicts, _conflict_opacity(conflicts)):
            x, y, d = c * _CELL, r * _CELL, _CELL
            out.append(f'<path class="conflict" data-count="{n}" stroke-opacity="{opacity:.3g}" '
                       f'd="M{x + 3} {y + 3}L{x + d - 3} {y + d - 3}M{x + d - 3} {y + 3}L{x + 3} {y + d - 3}"/>')
        out.append("</g>")
    if trails:
        out.append('<g class="trails" fill="none" stroke-width="3" stroke-opacity="0.35" stroke-linejoin="round">')
        for i, path in enumerate(padded):
            points = " ".join(f"{c * _CELL + _CELL / 2:g},{r * _CELL + _CELL / 2:g}" for r, c in path)
            out.append(f'<polyline class="trail" data-agent="{i}" points="{points}" stroke="{agent_colour(i)}"/>')
        out.append("</g>")
    out += ['<g class="agents" font-family="sans-serif" font-size="9" text-anchor="middle">']
    for i, path in enumerate(padded):
        values = ";".join(f"{c * _CELL + _CELL / 2:g} {r * _CELL + _CELL / 2:g}" for r, c in path)
        r0, c0 = path[0]
        out += [f'<g class="agent" data-agent="{i}" transform="translate({c0 * _CELL + _CELL / 2:g} '
                f'{r0 * _CELL + _CELL / 2:g})">',
                f'<circle r="{_CELL * 0.4:g}" fill="{agent_colour(i)}" stroke="#000000" stroke-width="0.5"/>',
                f'<text y="3" fill="{text_colour(agent_colour(i))}">{i}</text>']
        if any(i in c for c in sets):
            shown = ";".join("1" if i in c else "0" for c in sets)
            out += [f'<circle class="coupled" r="{_CELL * 0.55:g}" fill="none" stroke="#d02020" stroke-width="2" '
                    f'opacity="{1 if i in sets[0] else 0}">'
                    + ("" if steps == 1 else f'<animate attributeName="opacity" values="{shown}" '
                       f'keyTimes="{key_times}" calcMode="discrete" dur="{dur:g}s" repeatCount="indefinite"/>')
                    + "</circle>"]
        out += [
                f'<animateTransform attributeName="transform" type="translate" values="{values}" '
                f'keyTimes="{key_times}" calcMode="{calc}" dur="{dur:g}s" repeatCount="indefinite"/>',
                "</g>"]
    out += ["</g>",
            f'<rect class="time" x="0" y="{h * _CELL + 4}" width="0" height="{_BAR - 8}" fill="#3070b0" '
            'fill-opacity="0.5">',
            '<animate attributeName="width" '
            f'values="{";".join(f"{width * t / max(steps - 1, 1):g}" for t in range(steps))}" '
            f'keyTimes="{key_times}" calcMode="{calc}" dur="{dur:g}s" repeatCount="indefinite"/>',
            "</rect>",
            '<g class="clock" font-family="sans-serif" font-size="11" fill="#000000">']
    # The counter: one text per time step, shown during its step (discrete opacity animation).
    for t in range(steps):
        note = f", {len(sets[t])} coupled" if coupled is not None else ""
        if steps == 1:
            out.append(f'<text x="4" y="{h * _CELL + _BAR - 5}">t = 0 / 0{note}</text>')
            break
        shown = ";".join("1" if k == t else "0" for k in range(steps))
        out.append(f'<text x="4" y="{h * _CELL + _BAR - 5}" opacity="{1 if t == 0 else 0}">t = {t} / {steps - 1}{note}'
                   f'<animate attributeName="opacity" values="{shown}" keyTimes="{key_times}" calcMode="discrete" '
                   f'dur="{dur:g}s" repeatCount="indefinite"/></text>')
    out += ["</g>", "</svg>"]
    return "\n".join(out) + "\n"


def write_svg(path: Union[str, Path], grid: npt.NDArray[np.bool_], starts: Sequence[Cell], goals: Sequence[Cell],
              paths: Sequence[Sequence[Cell]], *, step_time: float = 0.4, title: str = "",
              trails: bool = False, coupled: Optional[Sequence[Sequence[int]]] = None,
              conflicts: Optional[Sequence[Tuple[int, int, int]]] = None) -> int:
    """Writes :func:`svg_animation` to ``path`` (atomically); returns the number of frames."""
    text = svg_animation(grid, starts, goals, paths, step_time=step_time, title=title, trails=trails,
                         coupled=coupled, conflicts=conflicts)
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(p)
    return max(len(q) for q in paths)


def write_gif(path: Union[str, Path], grid: npt.NDArray[np.bool_], goals: Sequence[Cell],
              paths: Sequence[Sequence[Cell]], *, step_time: float = 0.4, title: str = "",
              trails: bool = False, coupled: Optional[Sequence[Sequence[int]]] = None,
              conflicts: Optional[Sequence[Tuple[int, int, int]]] = None) -> int:
    """Writes a GIF, one frame per time step (matplotlib + Pillow), scaled to the map (about 14
    pixels per cell), with the agents' and goals' ids and the time step; returns the frame count.
    ``coupled`` and ``conflicts`` draw the M* layer as in :func:`svg_animation`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    padded = _padded(paths)
    steps = len(padded[0])
    sets = _coupled_sets(coupled, steps, len(padded))
    h, w = grid.shape
    colours = [agent_colour(i) for i in range(len(padded))]
    dpi = 100
    inches = (max(4.0, w * 14 / dpi), max(4.0, h * 14 / dpi + 0.5))
    fig, ax = plt.subplots(figsize=inches, dpi=dpi)
    ax.imshow(np.where(grid, 1.0, 0.25), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    ax.scatter([c for _, c in goals], [r for r, _ in goals], marker="s", s=60, facecolors="none", edgecolors=colours,
               linewidths=1.2)
    small = max(4.0, min(7.0, 140.0 / max(h, w)))
    for i, (r, c) in enumerate(goals):
        ax.text(c, r, str(i), ha="center", va="center", fontsize=small * 0.8, color="#606060")
    if conflicts:
        ax.scatter([c for _, c, _ in conflicts], [r for r, _, _ in conflicts], marker="x", s=40, linewidths=1.2,
                   color=[(0.82, 0.13, 0.13, a) for a in _conflict_opacity(conflicts)], zorder=2)
    if trails:
        for i, p in enumerate(padded):
            ax.plot([c for _, c in p], [r for r, _ in p], color=colours[i], alpha=0.35, linewidth=2)
    dots = ax.scatter([p[0][1] for p in padded], [p[0][0] for p in padded], s=70, c=colours, edgecolors="black",
                      linewidths=0.4, zorder=3)
    ids = [ax.text(p[0][1], p[0][0], str(i), ha="center", va="center", fontsize=small, zorder=4,
                   color=text_colour(colours[i]), fontweight="bold") for i, p in enumerate(padded)]
    rings = ax.scatter([], [], s=170, facecolors="none", edgecolors="#d02020", linewidths=1.8, zorder=5)
    head = f"{title}: " if title else ""

    def caption(t: int) -> str:
        return f"{head}t = {t} / {steps - 1}" + (f", {len(sets[t])} coupled" if coupled is not None else "")

    label = ax.set_title(caption(0), fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()

    def frame(t: int) -> Any:
        dots.set_offsets([(p[t][1], p[t][0]) for p in padded])
        rings.set_offsets(np.array([(padded[i][t][1], padded[i][t][0]) for i in sorted(sets[t])]).reshape(-1, 2))
        for text, p in zip(ids, padded):
            text.set_position((p[t][1], p[t][0]))
        label.set_text(caption(t))
        return (dots, rings, label, *ids)

    anim = FuncAnimation(fig, frame, frames=steps, blit=False)
    anim.save(str(path), writer=PillowWriter(fps=max(1, round(1.0 / step_time))))
    plt.close(fig)
    return steps
