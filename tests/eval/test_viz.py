"""``lmstar viz``: a valid animated SVG with one key frame per time step."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET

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
    line = lmstar_cli("viz", tmp_path / "elsewhere" / "r.txt", "-o", tmp_path / "x.svg", cwd=tmp_path / "elsewhere").assert_bad_input()
    assert "tiny.map" in line and "not found" in line
    line = lmstar_cli("viz", tmp_path / "missing.txt", "-o", tmp_path / "x.svg").assert_bad_input()
    assert "missing.txt" in line
