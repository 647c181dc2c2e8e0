//! Metrics computed by talus from any engine's snapshots and series, the
//! same code for every engine (talus gpu and cpu, LIGGGHTS, YADE).

pub mod bed;
pub mod contacts;
pub mod discharge;
pub mod energy;
pub mod impact;
pub mod packing;
