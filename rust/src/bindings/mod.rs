//! The Python extension `masi_fast._masi_fast`: thin wrappers that validate, release the GIL
//! and call the kernels. One file per domain; this one registers them and holds the one
//! mapping of kernel errors to Python exceptions.

use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;

use crate::error::KernelError;

mod chain;
mod cluster;
mod qtc;
mod transform;

/// Shape and value errors are `ValueError`; a size error (an output too large for memory or
/// for the address space) is `MemoryError`, and only that.
impl From<KernelError> for PyErr {
    fn from(err: KernelError) -> PyErr {
        match err {
            KernelError::Shape(msg) | KernelError::Value(msg) => PyValueError::new_err(msg),
            KernelError::Size(msg) => PyMemoryError::new_err(msg),
        }
    }
}

#[pymodule]
fn _masi_fast(m: &Bound<'_, PyModule>) -> PyResult<()> {
    qtc::register(m)?;
    transform::register(m)?;
    cluster::register(m)?;
    chain::register(m)?;
    Ok(())
}
