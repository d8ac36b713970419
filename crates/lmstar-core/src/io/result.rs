//! The LaCAM-style `result.txt` (the format mapf-visualizer reads).

use std::fmt::Write as _;
use std::path::Path;

use super::{numbered_lines, parse_uint, read_text, write_atomic};
use crate::error::{CoreError, Result};
use crate::grid::Cell;
use crate::instance::Instance;

/// A LaCAM-style `result.txt` (the format mapf-visualizer reads). All cells are `(row, col)`;
/// the file writes them as `(x,y)` = `(col,row)`.
///
/// Only `agents` and the solution are required of a file that is read: the other solvers that
/// write this format do not all write every key, and the costs are recomputed from the paths
/// by the validator anyway. `None` is a key the file does not have (and is not written).
#[derive(Clone, Debug, PartialEq)]
pub struct ResultFile {
    /// The map file (as the caller wants it written, usually the file name).
    pub map_file: Option<String>,
    /// Number of agents.
    pub agents: usize,
    /// The solver's name.
    pub solver: Option<String>,
    /// Whether a solution was found (read: the file's `solved=`, or whether it has solution
    /// lines when it has no `solved=`).
    pub solved: bool,
    /// Sum of costs.
    pub soc: Option<u64>,
    /// Sum of individual shortest-path lengths.
    pub soc_lb: Option<u64>,
    /// Makespan.
    pub makespan: Option<u64>,
    /// Sum of loss.
    pub sum_of_loss: Option<u64>,
    /// Computation time in milliseconds.
    pub comp_time_ms: Option<f64>,
    /// Starts, `(row, col)` (read: the file's `starts=`, or the first solution line).
    pub starts: Vec<(usize, usize)>,
    /// Goals, `(row, col)` (read: the file's `goals=`, or the last solution line).
    pub goals: Vec<(usize, usize)>,
    /// lmstar's own key `proven_bound=`: the solution's proven bound on `sum_of_loss` over the
    /// optimum (other readers of the format ignore it).
    pub proven_bound: Option<f64>,
    /// lmstar's own key `improvements=`: an anytime run's incumbents, each `(seconds, sum_of_loss,
    /// proven bound)`, written `t:cost:bound` and comma-separated (empty: not written).
    pub improvements: Vec<Improvement>,
    /// `solution[t][agent]`: the agent's `(row, col)` at time `t` (empty when unsolved).
    pub solution: Vec<Vec<(usize, usize)>>,
}

/// One improvement of an anytime run: `(seconds since the start, sum_of_loss, proven bound)`.
pub type Improvement = (f64, u64, f64);

impl ResultFile {
    /// Builds the result of `paths` on `instance`. `paths[i]` is agent `i`'s dense cells
    /// (`row * width + col`), possibly of different lengths (an agent stays on its last cell);
    /// empty `paths` means unsolved. The solution is written up to the longest path, the costs
    /// come from [`crate::solution::costs`] and `soc_lb` from the instance's BFS distances.
    ///
    /// # Panics
    /// If `paths` is not empty but has a different number of paths than agents, or an empty path.
    /// The result has no `proven_bound` and no `improvements`; set them on it where known.
    pub fn from_paths(
        instance: &Instance,
        map_file: impl Into<String>,
        solver: impl Into<String>,
        paths: &[Vec<Cell>],
        comp_time_ms: f64,
    ) -> ResultFile {
        let grid = instance.grid();
        let rc = |c: Cell| grid.row_col(c);
        let solved = !paths.is_empty();
        let costs = if solved {
            assert_eq!(paths.len(), instance.num_agents(), "ResultFile::from_paths: one path per agent");
            assert!(paths.iter().all(|p| !p.is_empty()), "ResultFile::from_paths: empty path");
            crate::solution::costs(instance, paths)
        } else {
            crate::solution::Costs { soc_lb: crate::solution::soc_lb(instance), ..Default::default() }
        };
        let horizon = paths.iter().map(Vec::len).max().unwrap_or(0);
        let solution = (0..horizon).map(|t| paths.iter().map(|p| rc(p[t.min(p.len() - 1)])).collect()).collect();
        ResultFile {
            map_file: Some(map_file.into()),
            agents: instance.num_agents(),
            solver: Some(solver.into()),
            solved,
            soc: Some(costs.soc),
            soc_lb: Some(costs.soc_lb),
            makespan: Some(costs.makespan),
            sum_of_loss: Some(costs.sum_of_loss),
            comp_time_ms: Some(comp_time_ms),
            starts: instance.starts().iter().map(|&c| rc(c)).collect(),
            goals: instance.goals().iter().map(|&c| rc(c)).collect(),
            proven_bound: None,
            improvements: Vec::new(),
            solution,
        }
    }
}

/// Appends `(x,y),` for each `(row, col)`: x = col, y = row.
fn push_xy_list(s: &mut String, cells: &[(usize, usize)]) {
    for &(r, c) in cells {
        let _ = write!(s, "({c},{r}),");
    }
}

/// The text of a result file: `agents=`, `map_file=`, `solver=`, `solved=` (1/0), `soc=`,
/// `soc_lb=`, `makespan=`, `sum_of_loss=`, `comp_time=` (milliseconds), `starts=`, `goals=`,
/// lmstar's `proven_bound=` and `improvements=` where known, `solution=`, then one line
/// `t:(x,y),(x,y),...,` per time step. Every `(row, col)` is written `(x,y)` = `(col,row)`, each
/// pair followed by a comma, as LaCAM writes it. Keys whose value is `None` are left out; numbers
/// are written in the shortest form that reads back exactly.
pub fn write_result(r: &ResultFile) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "agents={}", r.agents);
    if let Some(m) = &r.map_file {
        let _ = writeln!(s, "map_file={m}");
    }
    if let Some(solver) = &r.solver {
        let _ = writeln!(s, "solver={solver}");
    }
    let _ = writeln!(s, "solved={}", u8::from(r.solved));
    for (key, value) in [("soc", r.soc), ("soc_lb", r.soc_lb), ("makespan", r.makespan), ("sum_of_loss", r.sum_of_loss)]
    {
        if let Some(v) = value {
            let _ = writeln!(s, "{key}={v}");
        }
    }
    if let Some(t) = r.comp_time_ms {
        let _ = writeln!(s, "comp_time={t:.3}");
    }
    s.push_str("starts=");
    push_xy_list(&mut s, &r.starts);
    s.push_str("\ngoals=");
    push_xy_list(&mut s, &r.goals);
    s.push('\n');
    if let Some(b) = r.proven_bound {
        let _ = writeln!(s, "proven_bound={b}");
    }
    if !r.improvements.is_empty() {
        let list: Vec<String> = r.improvements.iter().map(|(t, c, b)| format!("{t}:{c}:{b}")).collect();
        let _ = writeln!(s, "improvements={}", list.join(","));
    }
    s.push_str("solution=\n");
    for (t, config) in r.solution.iter().enumerate() {
        let _ = write!(s, "{t}:");
        push_xy_list(&mut s, config);
        s.push('\n');
    }
    s
}

/// Writes [`write_result`]'s text to `path` atomically (temporary file, then rename).
///
/// # Errors
/// [`CoreError::Io`] naming `path`.
pub fn write_result_file(r: &ResultFile, path: impl AsRef<Path>) -> Result<()> {
    write_atomic(path.as_ref(), &write_result(r))
}

/// Parses `(x,y),(x,y),...` (a trailing comma allowed) into `(row, col)` = `(y, x)` pairs.
fn parse_xy_list(s: &str) -> std::result::Result<Vec<(usize, usize)>, String> {
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        let pos = s.len() - rest.len() + 1;
        let inner = rest
            .strip_prefix('(')
            .and_then(|r| r.split_once(')'))
            .ok_or_else(|| format!("malformed coordinate list at character {pos}: expected '(x,y)'"))?;
        let (pair, after) = inner;
        let (x, y) = pair
            .split_once(',')
            .and_then(|(x, y)| Some((x.trim().parse::<usize>().ok()?, y.trim().parse::<usize>().ok()?)))
            .ok_or_else(|| format!("malformed coordinate pair '({pair})' at character {pos}"))?;
        out.push((y, x));
        rest = after.trim_start();
        rest = rest.strip_prefix(',').unwrap_or(rest).trim_start();
    }
    Ok(out)
}

/// Parses a result file (see [`write_result`]; `(x,y)` is read as `(row, col) = (y, x)`).
///
/// Unknown keys (LaCAM writes more, e.g. `makespan_lb`, `seed`) are ignored. `path` is only used
/// in error messages. Required: `agents=` and `solution=` (with its lines, none when unsolved);
/// `starts=` / `goals=` default to the first / last solution line (required when there is no
/// solution), `solved=` to whether there are solution lines, and every other key is optional
/// (`None` when absent).
///
/// # Errors
/// [`CoreError::Parse`] naming the (1-based) line of a malformed line or value, a `starts`/`goals`/
/// solution line whose number of agents differs from `agents`, or solution lines out of order;
/// line 0 (shown as `path: msg`) for a missing key.
pub fn parse_result(text: &str, path: &Path) -> Result<ResultFile> {
    let err = |line: usize, msg: String| CoreError::parse(path, line, msg);
    let mut agents: Option<usize> = None;
    let mut map_file = None;
    let mut solver = None;
    let mut solved = None;
    let (mut soc, mut soc_lb, mut makespan, mut sum_of_loss) = (None, None, None, None);
    let mut comp_time_ms = None;
    let mut proven_bound = None;
    let mut improvements = Vec::new();
    // Coordinate lists with the line they came from.
    type Listed = (Vec<(usize, usize)>, usize);
    let mut starts: Option<Listed> = None;
    let mut goals: Option<Listed> = None;
    let mut solution: Vec<Listed> = Vec::new();
    let mut in_solution = false;
    for (no, line) in numbered_lines(text) {
        if line.trim().is_empty() {
            continue;
        }
        if in_solution {
            let (t, list) = line
                .split_once(':')
                .ok_or_else(|| err(no, format!("malformed solution line '{line}' (expected 't:(x,y),...')")))?;
            let t: usize = t
                .trim()
                .parse()
                .map_err(|_| err(no, format!("malformed time step '{}' in solution line", t.trim())))?;
            if t != solution.len() {
                return Err(err(no, format!("solution line for t = {t}, expected t = {}", solution.len())));
            }
            solution.push((parse_xy_list(list).map_err(|m| err(no, m))?, no));
            continue;
        }
        let (key, value) =
            line.split_once('=').ok_or_else(|| err(no, format!("malformed line '{line}' (expected 'key=value')")))?;
        let (key, value) = (key.trim(), value.trim());
        let num = |v: &str| -> Result<u64> { parse_uint(path, no, key, v) };
        match key {
            "agents" => agents = Some(parse_uint::<usize>(path, no, key, value)?),
            "map_file" => map_file = Some(value.to_string()),
            "solver" => solver = Some(value.to_string()),
            "solved" => {
                solved = Some(match value {
                    "1" | "true" => true,
                    "0" | "false" => false,
                    _ => return Err(err(no, format!("solved must be 1 or 0, got '{value}'"))),
                })
            }
            "soc" => soc = Some(num(value)?),
            "soc_lb" => soc_lb = Some(num(value)?),
            "makespan" => makespan = Some(num(value)?),
            "sum_of_loss" => sum_of_loss = Some(num(value)?),
            "comp_time" => {
                comp_time_ms =
                    Some(value.parse::<f64>().ok().filter(|v| v.is_finite() && *v >= 0.0).ok_or_else(|| {
                        err(no, format!("comp_time must be a non-negative number of milliseconds, got '{value}'"))
                    })?)
            }
            "proven_bound" => {
                proven_bound =
                    Some(value.parse::<f64>().ok().filter(|v| *v >= 1.0).ok_or_else(|| {
                        err(no, format!("proven_bound must be a number >= 1 (or inf), got '{value}'"))
                    })?)
            }
            "improvements" => improvements = parse_improvements(value).map_err(|m| err(no, m))?,
            "starts" => starts = Some((parse_xy_list(value).map_err(|m| err(no, m))?, no)),
            "goals" => goals = Some((parse_xy_list(value).map_err(|m| err(no, m))?, no)),
            "solution" => {
                if !value.is_empty() {
                    return Err(err(no, format!("unexpected text after 'solution=': '{value}'")));
                }
                in_solution = true;
            }
            _ => {} // unknown keys are ignored
        }
    }
    let missing = |k: &str| err(0, format!("missing '{k}=' line"));
    let agents = agents.ok_or_else(|| missing("agents"))?;
    let check = |what: &str, list: &[(usize, usize)], no: usize| -> Result<()> {
        if list.len() != agents {
            return Err(err(no, format!("{what} has {} agents, but agents={agents}", list.len())));
        }
        Ok(())
    };
    if !in_solution {
        return Err(missing("solution"));
    }
    for (t, (config, no)) in solution.iter().enumerate() {
        check(&format!("the solution line for t = {t}"), config, *no)?;
    }
    let ends = |what: &str, given: Option<Listed>, from_solution: Option<&Listed>| -> Result<Vec<(usize, usize)>> {
        match given {
            Some((list, no)) => {
                check(what, &list, no)?;
                Ok(list)
            }
            None => from_solution
                .map(|(c, _)| c.clone())
                .ok_or_else(|| err(0, format!("missing '{what}=' line (needed when there is no solution)"))),
        }
    };
    let starts = ends("starts", starts, solution.first())?;
    let goals = ends("goals", goals, solution.last())?;
    Ok(ResultFile {
        map_file,
        agents,
        solver,
        solved: solved.unwrap_or(!solution.is_empty()),
        soc,
        soc_lb,
        makespan,
        sum_of_loss,
        comp_time_ms,
        starts,
        goals,
        proven_bound,
        improvements,
        solution: solution.into_iter().map(|(c, _)| c).collect(),
    })
}

/// `t:cost:bound,...` (seconds >= 0, an integer sum of loss, a bound >= 1) as improvements.
fn parse_improvements(value: &str) -> std::result::Result<Vec<Improvement>, String> {
    let bad = |item: &str| format!("malformed improvement '{item}' (expected seconds:sum_of_loss:bound)");
    value
        .split(',')
        .filter(|item| !item.trim().is_empty())
        .map(|item| {
            let mut parts = item.trim().split(':');
            let (Some(t), Some(c), Some(b), None) = (parts.next(), parts.next(), parts.next(), parts.next()) else {
                return Err(bad(item));
            };
            let t = t.parse::<f64>().ok().filter(|t| t.is_finite() && *t >= 0.0).ok_or_else(|| bad(item))?;
            let c = c.parse::<u64>().map_err(|_| bad(item))?;
            let b = b.parse::<f64>().ok().filter(|b| *b >= 1.0).ok_or_else(|| bad(item))?;
            Ok((t, c, b))
        })
        .collect()
}

/// Reads a result file (see [`parse_result`]; `(x,y)` is `(row, col) = (y, x)`).
///
/// # Errors
/// [`CoreError::Io`] if the file cannot be read, [`CoreError::Parse`] as in [`parse_result`].
pub fn read_result(path: impl AsRef<Path>) -> Result<ResultFile> {
    let path = path.as_ref();
    parse_result(&read_text(path)?, path)
}
