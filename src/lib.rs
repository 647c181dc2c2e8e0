//! talus: a granular-physics validation harness. Scenarios of polydisperse
//! spheres run in talus's own engines (CPU reference; GPU), and the same
//! setups in YADE and LIGGGHTS; one metrics code compares them.

pub mod bench;
pub mod engine;
pub mod error;
pub mod interrupt;
pub mod io;
pub mod metrics;
pub mod output;
pub mod physics;
pub mod record;
pub mod refcodes;
pub mod report;
pub mod scenario;
pub mod spheres;
pub mod validate;

pub use error::{Error, InputError, Result};
