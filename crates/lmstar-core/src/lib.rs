//! `lmstar-core`: the M* family of multi-agent path finding planners on 4-connected grids.
//!
//! - [`grid`]: the grid and the five actions (`0 wait, 1 up, 2 down, 3 left, 4 right`);
//! - [`io`]: MovingAI `.map` / `.scen` reading and writing (x = column, y = row, converted here
//!   and nowhere else) and the LaCAM-style `result.txt`;
//! - [`instance`]: a validated instance;
//! - [`dist`]: BFS distance tables and individual optimal policies;
//! - [`solution`]: the independent solution validator and the costs;
//! - [`gen`]: the seeded random map / instance generator;
//! - [`policy`]: the individual-policy abstraction (where LM* plugs its model in);
//! - [`mstar`]: M*, rM*, ODM* and ODrM*;
//! - [`lacam`]: LaCAM*, PIBT-guided search over configurations for hundreds of agents;
//! - [`obs`]: the observations of the learned policy (the paper's 10 x 32 x 32 and the
//!   agent-centred window);
//! - [`samples`]: training samples rebuilt from solved instances.
//!
//! Inside the crate cells are `(row, col)` or dense indices `row * width + col`.

pub mod bound;
pub mod dist;
pub mod error;
pub mod gen;
pub mod grid;
pub mod instance;
pub mod io;
mod lacam;
#[cfg(feature = "onnx")]
pub mod model;
pub mod mstar;
pub mod obs;
pub mod policy;
pub mod rng;
pub mod samples;
pub mod solution;

pub use error::{CoreError, Endpoint, InstanceError, Result};
pub use grid::{Action, Cell, Grid};
pub use instance::Instance;
pub use mstar::{solve, solve_with_tables, PlannerKind, SolveOptions, SolveOutput, Stats, Status};
