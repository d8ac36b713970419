//! MovingAI `.map` / `.scen` and `result.txt` reading and writing, including the x = col,
//! y = row convention and every malformed-input message.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use lmstar_core::io::{
    parse_map, parse_result, parse_scen, read_map, read_result, read_scen, scen_instance, write_map, write_map_file,
    write_result, write_result_file, write_scen, write_scen_file, ResultFile, ScenEntry,
};
use lmstar_core::solution::validate;
use lmstar_core::{CoreError, Grid, Instance};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/movingai")
}

fn p() -> &'static Path {
    Path::new("test.map")
}

/// Asserts a parse error on `line` whose message contains `needle`; returns the message.
fn parse_err<T: std::fmt::Debug>(r: lmstar_core::Result<T>, line: usize, needle: &str) -> String {
    match r {
        Err(CoreError::Parse { line: l, msg, path }) => {
            assert_eq!(l, line, "wrong line for '{msg}'");
            assert!(msg.contains(needle), "message '{msg}' does not contain '{needle}'");
            let full = CoreError::Parse { path, line: l, msg: msg.clone() }.to_string();
            if line == 0 {
                // A problem of the whole file: "path: msg", no line number.
                assert!(full.starts_with(&format!("{}: ", p().display())) || !full.contains(":0:"), "{full}");
            } else {
                assert!(full.contains(&format!(":{line}: ")), "{full}");
            }
            msg
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

/// A scratch directory unique to one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lmstar-io-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

// ------------------------------------------------------------------------------------ .map

const SMALL: &str = "type octile\nheight 3\nwidth 5\nmap\n@@@@@\n@@@@.\n@@@@@\n";

#[test]
fn map_orientation_on_a_non_square_map() {
    // 3 rows (height = y), 5 columns (width = x); the only free cell is x = 4, y = 1.
    let g = parse_map(SMALL, p()).unwrap();
    assert_eq!((g.height(), g.width()), (3, 5));
    assert_eq!(g.num_free(), 1);
    let cell = g.cell(1, 4).unwrap();
    assert!(g.is_free(cell));
    assert_eq!(g.row_col(cell), (1, 4));
}

#[test]
fn map_every_terrain_character() {
    let text = "type octile\nheight 1\nwidth 7\nmap\n.GS@OTW\n";
    let g = parse_map(text, p()).unwrap();
    assert_eq!(g.free_mask(), &[true, true, true, false, false, false, false]);
}

#[test]
fn map_crlf_any_header_order_and_type_word() {
    let text = "width 5\r\ntype city\r\nheight 3\r\nmap\r\n@@@@@\r\n@@@@.\r\n@@@@@\r\n\r\n";
    assert_eq!(parse_map(text, p()).unwrap(), parse_map(SMALL, p()).unwrap());
}

#[test]
fn map_round_trip_text_and_file() {
    let g = Grid::from_ascii(&["..@..", "@...@", ".@@.."]).unwrap();
    let text = write_map(&g);
    assert_eq!(text, "type octile\nheight 3\nwidth 5\nmap\n..@..\n@...@\n.@@..\n");
    assert_eq!(parse_map(&text, p()).unwrap(), g);
    let dir = scratch("map");
    let path = dir.join("a.map");
    write_map_file(&g, &path).unwrap();
    assert_eq!(read_map(&path).unwrap(), g);
    // Overwriting works and leaves no temporary file behind.
    write_map_file(&Grid::from_ascii(&["."]).unwrap(), &path).unwrap();
    assert_eq!(read_map(&path).unwrap().num_cells(), 1);
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("a.map")]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn map_unreadable_file_is_an_io_error() {
    let e = read_map("/nonexistent/dir/x.map").unwrap_err();
    assert!(matches!(e, CoreError::Io { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/dir/x.map"));
    let e = write_map_file(&Grid::from_ascii(&["."]).unwrap(), "/nonexistent/dir/x.map").unwrap_err();
    assert!(matches!(e, CoreError::Io { .. }), "{e}");
}

#[test]
fn map_not_utf8() {
    let dir = scratch("utf8");
    let path = dir.join("bad.map");
    std::fs::write(&path, b"type octile\nheight 1\nwidth 1\nmap\n\xff\n").unwrap();
    parse_err(read_map(&path), 5, "not valid UTF-8");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn map_unknown_character_names_line_and_column() {
    let text = "type octile\nheight 2\nwidth 4\nmap\n....\n..x.\n";
    let msg = parse_err(parse_map(text, p()), 6, "unknown terrain character 'x' at column 3");
    assert!(msg.contains("x = 2"), "{msg}");
}

#[test]
fn map_wrong_row_length() {
    let text = "type octile\nheight 2\nwidth 4\nmap\n....\n...\n";
    parse_err(parse_map(text, p()), 6, "has 3 characters, expected width 4");
    let text = "type octile\nheight 2\nwidth 4\nmap\n.....\n....\n";
    parse_err(parse_map(text, p()), 5, "has 5 characters, expected width 4");
}

#[test]
fn map_too_few_and_too_many_rows() {
    let text = "type octile\nheight 3\nwidth 2\nmap\n..\n..\n";
    parse_err(parse_map(text, p()), 7, "too few rows: the header says height 3, found 2");
    let text = "type octile\nheight 1\nwidth 2\nmap\n..\n..\n";
    parse_err(parse_map(text, p()), 6, "too many rows");
}

#[test]
fn map_header_errors() {
    parse_err(parse_map("height 1\nwidth 1\nmap\n.\n", p()), 3, "no 'type' line");
    parse_err(parse_map("type octile\nwidth 1\nmap\n.\n", p()), 3, "no 'height' line");
    parse_err(parse_map("type octile\nheight 1\nmap\n.\n", p()), 3, "no 'width' line");
    parse_err(parse_map("type octile\nheight 1\nwidth 1\n.\n", p()), 4, "unknown header line '.'");
    parse_err(parse_map("type octile\nheight 1\nwidth 1\n", p()), 4, "missing 'map' line");
    parse_err(parse_map("", p()), 1, "missing 'map' line");
    parse_err(
        parse_map("type octile\nheight abc\nwidth 1\nmap\n.\n", p()),
        2,
        "height must be a positive integer, got 'abc'",
    );
    parse_err(
        parse_map("type octile\nheight 1\nwidth 0\nmap\n.\n", p()),
        3,
        "width must be a positive integer, got '0'",
    );
    parse_err(parse_map("type octile\nheight 1\nwidth -4\nmap\n.\n", p()), 3, "got '-4'");
    parse_err(parse_map("type octile\nheight 1\nheight 1\nwidth 1\nmap\n.\n", p()), 3, "repeated (first on line 2)");
    parse_err(parse_map("type\nheight 1\nwidth 1\nmap\n.\n", p()), 1, "has no value");
    parse_err(parse_map("type octile\nheight 1 2\nwidth 1\nmap\n.\n", p()), 2, "malformed header line");
    parse_err(parse_map("type octile\nheight 100000\nwidth 100000\nmap\n.\n", p()), 4, "too large");
}

// ----------------------------------------------------------------------------------- .scen

fn entry(start: (usize, usize), goal: (usize, usize)) -> ScenEntry {
    ScenEntry { bucket: 0, map: "small.map".into(), width: 5, height: 3, start, goal, optimal_length: 1.0 }
}

#[test]
fn scen_orientation_and_round_trip() {
    let text = "version 1\n3\tsmall.map\t5\t3\t4\t1\t0\t2\t6.5\n";
    let e = parse_scen(text, p()).unwrap();
    assert_eq!(
        e,
        vec![ScenEntry {
            bucket: 3,
            map: "small.map".into(),
            width: 5,
            height: 3,
            start: (1, 4), // y = 1 is the row, x = 4 the column
            goal: (2, 0),
            optimal_length: 6.5,
        }]
    );
    assert_eq!(write_scen(&e), "version 1\n3\tsmall.map\t5\t3\t4\t1\t0\t2\t6.50000000\n");
    assert_eq!(parse_scen(&write_scen(&e), p()).unwrap(), e);
    let dir = scratch("scen");
    let path = dir.join("a.scen");
    write_scen_file(&e, &path).unwrap();
    assert_eq!(read_scen(&path).unwrap(), e);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scen_crlf_whitespace_fallback_blank_lines_and_version_1_0() {
    let text = "version 1.0\r\n\r\n0 small.map 5 3 4 1 0 2 1.5\r\n1\tsmall.map\t5\t3\t0\t0\t1\t0\t1\t\r\n\r\n";
    let e = parse_scen(text, p()).unwrap();
    assert_eq!(e.len(), 2);
    assert_eq!((e[0].start, e[0].goal, e[0].optimal_length), ((1, 4), (2, 0), 1.5));
    assert_eq!((e[1].bucket, e[1].start, e[1].goal), (1, (0, 0), (0, 1)));
    // A map name with a space survives tab splitting.
    let e = parse_scen("version 1\n0\tmy map.map\t5\t3\t0\t0\t1\t0\t1\n", p()).unwrap();
    assert_eq!(e[0].map, "my map.map");
}

#[test]
fn scen_errors() {
    parse_err(parse_scen("", p()), 1, "empty scenario file");
    parse_err(parse_scen("0\tm\t5\t3\t0\t0\t1\t0\t1\n", p()), 1, "the first line must be 'version 1'");
    parse_err(parse_scen("version 2\n", p()), 1, "unsupported scenario version '2'");
    parse_err(parse_scen("version 1\n0\tm\t5\t3\t0\t0\t1\t0\n", p()), 2, "expected 9 fields");
    parse_err(parse_scen("version 1\n\n0\tm\t5\t3\t0\t0\t1\t0\t1\t7\n", p()), 3, "found 10");
    parse_err(
        parse_scen("version 1\n0\tm\t5\t3\ta\t0\t1\t0\t1\n", p()),
        2,
        "start_x must be a non-negative integer, got 'a'",
    );
    parse_err(parse_scen("version 1\n0\tm\t5\t3\t0\t-1\t1\t0\t1\n", p()), 2, "start_y must be");
    parse_err(parse_scen("version 1\nb\tm\t5\t3\t0\t0\t1\t0\t1\n", p()), 2, "bucket must be");
    parse_err(parse_scen("version 1\n0\tm\t5\tx\t0\t0\t1\t0\t1\n", p()), 2, "height must be");
    parse_err(
        parse_scen("version 1\n0\tm\t5\t3\t0\t0\t1\t0\tnan\n", p()),
        2,
        "optimal_length must be a non-negative number",
    );
    parse_err(
        parse_scen("version 1\n0\tm\t5\t3\t5\t0\t1\t0\t1\n", p()),
        2,
        "start x=5 y=0 is outside the entry's own 5x3",
    );
    parse_err(parse_scen("version 1\n0\tm\t5\t3\t0\t0\t1\t3\t1\n", p()), 2, "goal x=1 y=3 is outside");
    let e = read_scen("/nonexistent/x.scen").unwrap_err();
    assert!(matches!(e, CoreError::Io { .. }), "{e}");
}

fn small_grid() -> Arc<Grid> {
    // 3 rows, 5 columns:
    //   y=0  . . . . .
    //   y=1  . @ @ @ .
    //   y=2  . . @ . @     (x=3, y=2) is an isolated free cell
    Arc::new(Grid::from_ascii(&[".....", ".@@@.", "..@.@"]).unwrap())
}

#[test]
fn scen_instance_orientation() {
    let grid = small_grid();
    let entries = vec![entry((1, 4), (2, 0)), entry((0, 0), (0, 4))];
    let inst = scen_instance(grid.clone(), &entries, 2, Path::new("s.scen")).unwrap();
    assert_eq!(inst.starts(), &[grid.cell(1, 4).unwrap(), grid.cell(0, 0).unwrap()]);
    assert_eq!(inst.goals(), &[grid.cell(2, 0).unwrap(), grid.cell(0, 4).unwrap()]);
    let one = scen_instance(grid, &entries, 1, Path::new("s.scen")).unwrap();
    assert_eq!(one.num_agents(), 1);
}

fn scen_inst_err(entries: &[ScenEntry], k: usize) -> CoreError {
    scen_instance(small_grid(), entries, k, Path::new("dir/s.scen")).unwrap_err()
}

#[test]
fn scen_instance_agent_counts() {
    let entries = vec![entry((0, 0), (0, 1))];
    let e = scen_inst_err(&entries, 40);
    assert!(matches!(e, CoreError::InvalidArgument(_)), "{e}");
    assert!(e.to_string().contains("dir/s.scen: scenario has only 1 agents, asked for 40"), "{e}");
    let e = scen_inst_err(&entries, 0);
    assert!(e.to_string().contains("at least 1"), "{e}");
}

#[test]
fn scen_instance_validation_errors_name_file_and_line() {
    let ok = entry((0, 0), (0, 1));
    let check = |bad: ScenEntry, line: usize, needle: &str| {
        let e = scen_inst_err(&[ok.clone(), bad], 2);
        let s = e.to_string();
        assert!(s.starts_with(&format!("dir/s.scen:{line}: agent 1: ")), "{s}");
        assert!(s.contains(needle), "'{s}' does not contain '{needle}'");
    };
    check(
        ScenEntry { width: 32, ..entry((0, 2), (0, 3)) },
        3,
        "width 32 and height 3, but the map is width 5, height 3",
    );
    check(entry((1, 1), (0, 3)), 3, "start x=1 y=1 (row 1, col 1) is a blocked cell");
    check(entry((0, 2), (2, 4)), 3, "goal x=4 y=2 (row 2, col 4) is a blocked cell");
    check(entry((0, 0), (0, 3)), 3, "start x=0 y=0 (row 0, col 0) is also the start of agent 0 (line 2)");
    check(entry((0, 2), (0, 1)), 3, "goal x=1 y=0 (row 0, col 1) is also the goal of agent 0 (line 2)");
    check(entry((0, 2), (2, 3)), 3, "goal x=3 y=2 (row 2, col 3) is unreachable from start x=2 y=0 (row 0, col 2)");
    check(entry((0, 2), (3, 0)), 3, "goal x=0 y=3 (row 3, col 0) is outside the 5x3 (width x height) map");
}

// ------------------------------------------------------------------------------- shipped data

#[test]
fn shipped_maps_and_scenarios() {
    let dir = data_dir();
    let maps = ["random-32-32-20", "room-32-32-4", "maze-32-32-2", "maze-32-32-4"];
    let mut scen_files = 0;
    for m in maps {
        let grid = Arc::new(read_map(dir.join(format!("{m}.map"))).unwrap());
        assert_eq!((grid.height(), grid.width()), (32, 32), "{m}");
        for k in 1..=5 {
            let path = dir.join(format!("{m}-random-{k}.scen"));
            if !path.exists() {
                continue;
            }
            scen_files += 1;
            let entries = read_scen(&path).unwrap();
            assert!(entries.len() >= 60, "{}", path.display());
            assert!(entries.iter().all(|e| e.map == format!("{m}.map") && e.width == 32 && e.height == 32));
            // Every entry of a shipped scenario forms one valid instance (this fails if x and y
            // were swapped: dozens of starts would land on blocked cells).
            let inst = scen_instance(grid.clone(), &entries, entries.len(), &path).unwrap();
            assert_eq!(inst.num_agents(), entries.len());
        }
    }
    assert_eq!(scen_files, 16);
    // Known facts.
    let random = read_map(dir.join("random-32-32-20.map")).unwrap();
    assert_eq!(random.num_free(), 819); // 205 of 1024 cells blocked ('@' and 'T')
    let entries = read_scen(dir.join("random-32-32-20-random-1.scen")).unwrap(); // CRLF file
    assert_eq!(entries.len(), 409);
    assert_eq!(
        entries[0],
        ScenEntry {
            bucket: 7,
            map: "random-32-32-20.map".into(),
            width: 32,
            height: 32,
            start: (16, 5), // file: start_x 5, start_y 16
            goal: (24, 31), // file: goal_x 31, goal_y 24
            optimal_length: 31.31370850,
        }
    );
    assert_eq!((entries[1].start, entries[1].goal), ((29, 21), (22, 24)));
}

// ---------------------------------------------------------------------------------- result

fn sample_result() -> ResultFile {
    ResultFile {
        map_file: Some("small.map".into()),
        agents: 2,
        solver: Some("odrmstar".into()),
        solved: true,
        soc: Some(3),
        soc_lb: Some(3),
        makespan: Some(2),
        sum_of_loss: Some(3),
        comp_time_ms: Some(1.5),
        starts: vec![(1, 4), (0, 0)],
        goals: vec![(0, 4), (0, 2)],
        proven_bound: None,
        improvements: vec![],
        solution: vec![vec![(1, 4), (0, 0)], vec![(0, 4), (0, 1)], vec![(0, 4), (0, 2)]],
    }
}

const SAMPLE_TEXT: &str = "agents=2\nmap_file=small.map\nsolver=odrmstar\nsolved=1\nsoc=3\nsoc_lb=3\nmakespan=2\n\
sum_of_loss=3\ncomp_time=1.500\nstarts=(4,1),(0,0),\ngoals=(4,0),(2,0),\nsolution=\n0:(4,1),(0,0),\n1:(4,0),(1,0),\n\
2:(4,0),(2,0),\n";

#[test]
fn result_write_exact_text_and_round_trip() {
    let r = sample_result();
    assert_eq!(write_result(&r), SAMPLE_TEXT);
    assert_eq!(parse_result(SAMPLE_TEXT, p()).unwrap(), r);
    let dir = scratch("result");
    let path = dir.join("result.txt");
    write_result_file(&r, &path).unwrap();
    assert_eq!(read_result(&path).unwrap(), r);
    std::fs::remove_dir_all(&dir).unwrap();
    // Unsolved: no solution lines.
    let u = ResultFile { solved: false, solution: vec![], ..sample_result() };
    assert!(write_result(&u).ends_with("solution=\n"));
    assert_eq!(parse_result(&write_result(&u), p()).unwrap(), u);
}

#[test]
fn result_proven_bound_and_improvements_round_trip_before_the_solution() {
    let r = ResultFile {
        proven_bound: Some(1.25),
        improvements: vec![(0.001, 5, 1.5), (0.25, 4, 1.25)],
        ..sample_result()
    };
    let text = write_result(&r);
    assert!(
        text.contains("goals=(4,0),(2,0),\nproven_bound=1.25\nimprovements=0.001:5:1.5,0.25:4:1.25\nsolution=\n"),
        "{text}"
    );
    assert_eq!(parse_result(&text, p()).unwrap(), r);
    // Exact floats read back exactly; an unbounded run writes inf.
    let odd = ResultFile {
        proven_bound: Some(f64::INFINITY),
        improvements: vec![(1.0 / 3.0, 7, 7.0 / 6.0)],
        ..sample_result()
    };
    assert_eq!(parse_result(&write_result(&odd), p()).unwrap(), odd);
    let replace = |from: &str, to: &str| text.replace(from, to);
    parse_err(parse_result(&replace("proven_bound=1.25", "proven_bound=0.5"), p()), 12, "proven_bound must be");
    parse_err(parse_result(&replace("0.001:5:1.5", "0.001:5"), p()), 13, "malformed improvement '0.001:5'");
    parse_err(parse_result(&replace("0.001:5:1.5", "0.001:x:1.5"), p()), 13, "malformed improvement");
}

#[test]
fn result_lacam_style_input() {
    // Extra keys, CRLF, integer comp_time, no trailing commas.
    let text = "agents=1\r\nmap_file=m.map\r\nsolver=planner\r\nsolved=1\r\nsoc=1\r\nsoc_lb=1\r\nmakespan=1\r\n\
makespan_lb=1\r\nsum_of_loss=1\r\nsum_of_loss_lb=1\r\ncomp_time=12\r\nseed=0\r\nstarts=(3,2)\r\ngoals=(4,2)\r\n\
solution=\r\n0:(3,2)\r\n1:(4,2),\r\n";
    let r = parse_result(text, p()).unwrap();
    assert_eq!(r.comp_time_ms, Some(12.0));
    assert_eq!(r.starts, vec![(2, 3)]);
    assert_eq!(r.solution, vec![vec![(2, 3)], vec![(2, 4)]]);
}

#[test]
fn result_errors() {
    let replace = |from: &str, to: &str| SAMPLE_TEXT.replace(from, to);
    parse_err(parse_result(&replace("soc=3\n", "soc 3\n"), p()), 5, "expected 'key=value'");
    parse_err(parse_result(&replace("soc=3\n", "soc=x\n"), p()), 5, "soc must be a non-negative integer");
    parse_err(parse_result(&replace("solved=1", "solved=yes"), p()), 4, "solved must be 1 or 0");
    parse_err(parse_result(&replace("comp_time=1.500", "comp_time=-1"), p()), 9, "comp_time must be");
    parse_err(parse_result(&replace("starts=(4,1),", "starts=(4;1),"), p()), 10, "malformed coordinate pair");
    parse_err(parse_result(&replace("starts=(4,1),", "starts=4,1),"), p()), 10, "expected '(x,y)'");
    parse_err(
        parse_result(&replace("goals=(4,0),(2,0),", "goals=(4,0),"), p()),
        11,
        "goals has 1 agents, but agents=2",
    );
    parse_err(
        parse_result(&replace("1:(4,0),(1,0),", "1:(4,0),"), p()),
        14,
        "the solution line for t = 1 has 1 agents",
    );
    parse_err(parse_result(&replace("1:(4,0)", "5:(4,0)"), p()), 14, "solution line for t = 5, expected t = 1");
    parse_err(parse_result(&replace("1:(4,0),(1,0),", "(4,0),(1,0),"), p()), 14, "malformed solution line");
    parse_err(parse_result(&replace("solution=", "solution=x"), p()), 12, "unexpected text after 'solution='");
    parse_err(parse_result(&replace("agents=2\n", ""), p()), 0, "missing 'agents=' line");
    parse_err(parse_result(&SAMPLE_TEXT[..SAMPLE_TEXT.find("solution=").unwrap()], p()), 0, "missing 'solution='");
    // Without a solution, starts and goals must be given.
    parse_err(parse_result("agents=1\nsolution=\n", p()), 0, "missing 'starts=' line");
    // A missing key is a problem of the whole file: no ":0" in the message.
    let e = parse_result("solution=\n", p()).unwrap_err().to_string();
    assert!(!e.contains(":0"), "{e}");
    assert!(e.ends_with(": missing 'agents=' line"), "{e}");
    let e = read_result("/nonexistent/result.txt").unwrap_err();
    assert!(matches!(e, CoreError::Io { .. }), "{e}");
}

#[test]
fn result_minimal_lacam_file() {
    // Only agents and the solution: every other key is optional, starts and goals come from
    // the first and last solution lines, and a file with solution lines counts as solved.
    let r = parse_result("agents=2\nsolution=\n0:(4,1),(0,0),\n1:(4,0),(1,0),\n2:(4,0),(2,0),\n", p()).unwrap();
    let want = ResultFile {
        map_file: None,
        solver: None,
        soc: None,
        soc_lb: None,
        makespan: None,
        sum_of_loss: None,
        comp_time_ms: None,
        ..sample_result()
    };
    assert_eq!(r, want);
    // A None key is not written, and the text reads back the same.
    let text = write_result(&want);
    assert!(!text.contains("soc=") && !text.contains("map_file=") && !text.contains("comp_time="), "{text}");
    assert_eq!(parse_result(&text, p()).unwrap(), want);
    // What LaCAM3 writes: every key, some ignored.
    let lacam = "agents=2\nmap_file=small.map\nsolver=LaCAM\nsolved=1\nsoc=3\nsoc_lb=3\nmakespan=2\n\
makespan_lb=2\nsum_of_loss=3\nsum_of_loss_lb=3\ncomp_time=0\nseed=0\nstarts=(4,1),(0,0),\ngoals=(4,0),(2,0),\n\
solution=\n0:(4,1),(0,0),\n1:(4,0),(1,0),\n2:(4,0),(2,0),\n";
    let r = parse_result(lacam, p()).unwrap();
    assert_eq!((r.solver.as_deref(), r.soc, r.comp_time_ms), (Some("LaCAM"), Some(3), Some(0.0)));
    assert_eq!(r.solution, sample_result().solution);
}

#[test]
fn result_from_paths() {
    let grid = small_grid();
    let inst = Instance::new(grid.clone(), &[(1, 4), (0, 0)], &[(0, 4), (0, 2)]).unwrap();
    let c = |r: usize, col: usize| (r * 5 + col) as u32;
    // Agent 1's path is shorter than agent 0's: it stays on its last cell.
    let paths = vec![vec![c(1, 4), c(0, 4), c(0, 4)], vec![c(0, 0), c(0, 1), c(0, 2)]];
    assert!(validate(&inst, &paths).is_valid());
    let r = ResultFile::from_paths(&inst, "small.map", "odrmstar", &paths, 1.5);
    assert_eq!(r, sample_result());
    let short = vec![vec![c(1, 4), c(0, 4)], vec![c(0, 0), c(0, 1), c(0, 2)]];
    assert_eq!(ResultFile::from_paths(&inst, "small.map", "odrmstar", &short, 1.5), sample_result());
    let unsolved = ResultFile::from_paths(&inst, "small.map", "odrmstar", &[], 2.0);
    assert!(!unsolved.solved);
    assert_eq!((unsolved.soc, unsolved.soc_lb, unsolved.solution.len()), (Some(0), Some(3), 0));
}

#[test]
fn scen_map_names_are_compared_by_file_name() {
    use lmstar_core::io::scen_map_mismatch;
    let entry = |map: &str| ScenEntry {
        bucket: 0,
        map: map.into(),
        width: 5,
        height: 3,
        start: (0, 0),
        goal: (0, 1),
        optimal_length: 1.0,
    };
    let map = Path::new("/data/maps/small.map");
    let ok = [entry("small.map"), entry("maps/small.map"), entry("C:\\maps\\small.map")];
    assert_eq!(scen_map_mismatch(&ok, 3, map), None);
    let bad = [entry("small.map"), entry("Small.map"), entry("other.map")];
    assert_eq!(scen_map_mismatch(&bad, 1, map), None); // only the first k entries count
    assert_eq!(scen_map_mismatch(&bad, 3, map), Some((1, "Small.map".to_string())));
}
