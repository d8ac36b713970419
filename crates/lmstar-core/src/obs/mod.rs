//! Observations of the learned policy.
//!
//! - [`paper`]: the paper's whole-map `10 x 32 x 32` observation (maps up to 32 x 32), for
//!   reproducing the paper's model (its items are re-exported here);
//! - [`local`]: the agent-centred `8 x 11 x 11` window that works on any map size and makes the
//!   shortest moves explicit; the default model's input.

pub mod local;
pub mod paper;

pub use paper::*;
