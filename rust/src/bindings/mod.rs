//! The Python extension `masi_fast._masi_fast`: thin wrappers that validate, release the GIL
//! and call the kernels. One file per domain; this one only registers them.

use pyo3::prelude::*;

mod chain;
mod cluster;
mod qtc;
mod transform;

#[pymodule]
fn _masi_fast(m: &Bound<'_, PyModule>) -> PyResult<()> {
    qtc::register(m)?;
    transform::register(m)?;
    cluster::register(m)?;
    chain::register(m)?;
    Ok(())
}
