"""``lmstar viz``: a valid animated SVG with one key frame per time step."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import lmstar
from lmstar.viz import svg_animation

NS = {"svg": "http://www.w3.org/2000/svg"}
ROOM_MAP = lmstar.data_path("room-32-32-4.map")
ROOM_SCEN = lmstar.data_path("room-32-32-4-random-1.scen")


def frames_of(svg: ET.Element):
    agents = svg.findall(".//svg:g[@class='agent']", NS)
    counts = []
    for g in agents:
        (anim,) = g.findall("svg:animateTransform", NS)
        values = anim.get("values").split(";")
        assert len(values) == len(anim.get("keyTimes").split(";"))
        counts.append(len(values))
    return agents, counts


def test_viz_of_a_solved_result(lmstar_cli, tmp_path):
    result = tmp_path / "result.txt"
    assert lmstar_cli("solve", "-m", ROOM_MAP, "-i", ROOM_SCEN, "-N", 6, "-e", "1.1", "-o", result).code == 0
    run = lmstar_cli("viz", result, "-o", tmp_path / "out.svg", "--gif", tmp_path / "out.gif")
    assert run.code == 0, run.err
    res = lmstar.read_result(result)
    steps = len(res["paths"][0])
    assert steps == res["makespan"] + 1
    svg = ET.parse(tmp_path / "out.svg").getroot()
    assert svg.tag == "{http://www.w3.org/2000/svg}svg"
    agents, counts = frames_of(svg)
    assert len(agents) == 6 and counts == [steps] * 6
    assert len(svg.findall(".//svg:rect[@class='goal']", NS)) == 6
    # the key frames are the paths: agent 2 at time t sits at the centre of its cell
    values = agents[2].find("svg:animateTransform", NS).get("values").split(";")
    for t, (r, c) in enumerate(res["paths"][2]):
        assert values[t] == f"{c * 20 + 10} {r * 20 + 10}"
    grid = lmstar.read_map(ROOM_MAP)
    blocked = sum(int(e.get("width")) // 20 for e in svg.findall(".//svg:g[@class='blocked']/svg:rect", NS))
    assert blocked == int((~grid).sum())
    assert f"{steps} frames" in run.out
    from PIL import Image

    assert Image.open(tmp_path / "out.gif").n_frames == steps


def test_paths_of_different_lengths_are_padded():
    grid = lmstar.parse_map("type octile\nheight 1\nwidth 4\nmap\n....\n")
    svg = ET.fromstring(svg_animation(grid, [(0, 0), (0, 3)], [(0, 1), (0, 3)], [[(0, 0), (0, 1)], [(0, 3)]]))
    agents, counts = frames_of(svg)
    assert counts == [2, 2] and svg.get("data-steps") == "2"
    assert agents[1].find("svg:animateTransform", NS).get("values") == "70 10;70 10"
    with pytest.raises(ValueError):
        svg_animation(grid, [(0, 0)], [(0, 1)], [[]])


def test_viz_finds_the_map_next_to_the_result_or_fails_clearly(lmstar_cli, tmp_path):
    grid = lmstar.parse_map("type octile\nheight 3\nwidth 3\nmap\n...\n.@.\n...\n")
    lmstar.write_map(str(tmp_path / "tiny.map"), grid)
    lmstar.write_result(str(tmp_path / "r.txt"), "tiny.map", grid, [(0, 0)], [(0, 2)], [[(0, 0), (0, 1), (0, 2)]])
    run = lmstar_cli("viz", tmp_path / "r.txt", "-o", tmp_path / "r.svg")
    assert run.code == 0, run.err
    _, counts = frames_of(ET.parse(tmp_path / "r.svg").getroot())
    assert counts == [3]
    (tmp_path / "elsewhere").mkdir()
    shutil.move(str(tmp_path / "r.txt"), tmp_path / "elsewhere" / "r.txt")
    line = lmstar_cli("viz", tmp_path / "elsewhere" / "r.txt", "-o", tmp_path / "x.svg",
                      cwd=tmp_path / "elsewhere").assert_bad_input()
    assert "tiny.map" in line and "not found" in line
    line = lmstar_cli("viz", tmp_path / "missing.txt", "-o", tmp_path / "x.svg").assert_bad_input()
    assert "missing.txt" in line


def test_the_viewer_shows_time_ids_and_trails(tmp_path):
    from lmstar.viz import agent_colour, text_colour, write_gif

    grid, starts, goals = lmstar.load_instance(ROOM_MAP, ROOM_SCEN, 12)
    res = lmstar.solve(grid, starts, goals, inflation=1.1)
    steps = max(len(p) for p in res.paths)
    svg = ET.fromstring(svg_animation(grid, starts, goals, res.paths, trails=True))
    clock = [t.text.strip() for t in svg.findall(".//svg:g[@class='clock']/svg:text", NS)]
    assert clock == [f"t = {t} / {steps - 1}" for t in range(steps)]
    # Exactly one counter is visible at each key time.
    shown = [t.find("svg:animate", NS).get("values").split(";")
             for t in svg.findall(".//svg:g[@class='clock']/svg:text", NS)]
    assert all(sum(int(v[k]) for v in shown) == 1 for k in range(steps))
    goal_ids = [t.text for t in svg.findall(".//svg:g[@class='goal-ids']/svg:text", NS)]
    assert goal_ids == [str(i) for i in range(12)]
    trails = svg.findall(".//svg:polyline[@class='trail']", NS)
    assert len(trails) == 12 and len(trails[0].get("points").split()) == steps
    assert not ET.fromstring(svg_animation(grid, starts, goals, res.paths)).findall(".//svg:polyline", NS)
    # Distinct colours for many agents, and ids that read on them.
    colours = [agent_colour(i) for i in range(80)]
    assert len(set(colours)) == 80
    assert {text_colour("#ffff00"), text_colour("#202080")} == {"#000000", "#ffffff"}
    # The GIF is scaled to the map (about 14 px per cell) and has one frame per step.
    from PIL import Image

    gif = tmp_path / "a.gif"
    assert write_gif(gif, grid, goals, res.paths, title="room", trails=True) == steps
    with Image.open(gif) as im:
        assert im.n_frames == steps and im.size[0] >= 32 * 14 - 20


def test_the_mstar_layer_rings_the_coupled_agents_and_marks_conflicts(tmp_path, lmstar_cli):
    from lmstar.viz import write_gif

    grid, starts, goals = lmstar.load_instance(ROOM_MAP, ROOM_SCEN, 20)
    res = lmstar.solve(grid, starts, goals, planner="mstar", inflation=1.1)
    steps = max(len(p) for p in res.paths)
    # One collision set per time step, the agents coupled in the node the step came from.
    assert len(res.coupled) == steps and any(res.coupled)
    assert all(c == sorted(set(c)) and all(0 <= a < 20 for a in c) for c in res.coupled)
    assert max(len(c) for c in res.coupled) <= res.max_collision_set
    svg = ET.fromstring(svg_animation(grid, starts, goals, res.paths, coupled=res.coupled,
                                      conflicts=res.conflict_cells))
    rings = svg.findall(".//svg:circle[@class='coupled']", NS)
    ever = sorted({a for c in res.coupled for a in c})
    assert len(rings) == len(ever) > 0
    for ring, agent in zip(rings, ever):
        shown = ring.find("svg:animate", NS).get("values").split(";")
        assert shown == ["1" if agent in c else "0" for c in res.coupled]
    crosses = svg.findall(".//svg:g[@class='conflicts']/svg:path", NS)
    assert [int(x.get("data-count")) for x in crosses] == [n for _, _, n in res.conflict_cells]
    clock = [t.text.strip() for t in svg.findall(".//svg:g[@class='clock']/svg:text", NS)]
    assert clock == [f"t = {t} / {steps - 1}, {len(res.coupled[t])} coupled" for t in range(steps)]
    assert write_gif(tmp_path / "m.gif", grid, goals, res.paths, coupled=res.coupled,
                     conflicts=res.conflict_cells) == steps
    with pytest.raises(ValueError, match="coupled"):
        svg_animation(grid, starts, goals, res.paths, coupled=[[99]])
    # From the CLI: lmstar solve --svg / --gif.
    run = lmstar_cli("solve", "-m", ROOM_MAP, "-i", ROOM_SCEN, "-N", 20, "--planner", "mstar", "-e", 1.1,
                     "--svg", tmp_path / "s.svg", "--gif", tmp_path / "s.gif")
    assert run.code == 0, run.err
    assert ET.parse(tmp_path / "s.svg").getroot().findall(".//svg:circle[@class='coupled']", NS)
    assert (tmp_path / "s.gif").stat().st_size > 0 and "wrote" in run.out


def test_an_agent_alone_is_never_coupled():
    grid = np.ones((3, 5), bool)
    res = lmstar.solve(grid, [(0, 0)], [(2, 4)], planner="mstar")
    assert res.coupled == [[]] * len(res.paths[0])
