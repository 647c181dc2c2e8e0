//! Metrics computed by talus from any engine's snapshots and series, the
//! same code for every engine.

pub mod packing;
