//! masi's Rust core. Domain kernels (`qtc`, `bc`, `chain`, `transform`, `cluster`, `velocity`,
//! `darnn`) are plain Rust on ndarray views and return [`error::KernelResult`]; `bindings` is
//! the only module that knows about Python.

pub mod bc;
pub mod chain;
pub mod cluster;
pub mod darnn;
pub mod error;
pub mod own_tracks;
pub mod qtc;
pub mod transform;
pub mod velocity;

mod bindings;
