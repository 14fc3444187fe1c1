//! The Python extension `masi_fast._masi_fast`: thin wrappers that release the GIL and call
//! the kernels. One file per domain and `common` for what they share; this one registers them,
//! defines masi_fast's exception classes and holds the one mapping of kernel errors to Python
//! exceptions: every failure of a kernel or of a binding's own check is a [`KernelError`]
//! and goes through it.

use pyo3::exceptions::{PyMemoryError, PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::error::KernelError;

mod chain;
mod cluster;
mod common;
mod darnn;
mod qtc;
mod transform;

pyo3::create_exception!(
    masi_fast,
    ShapeError,
    PyValueError,
    "An array argument of the wrong shape, or arrays whose shapes do not fit together (a \
     ValueError)."
);
pyo3::create_exception!(
    masi_fast,
    DTypeError,
    PyTypeError,
    "An array argument of the wrong dtype: not real numbers, not integers, not bools (a \
     TypeError)."
);

/// A shape error is `masi_fast.ShapeError` (a `ValueError`), a value error `ValueError`; a size
/// error (an output too large for memory or for the address space) is `MemoryError`, and only
/// that.
impl From<KernelError> for PyErr {
    fn from(err: KernelError) -> PyErr {
        match err {
            KernelError::Shape(msg) => ShapeError::new_err(msg),
            KernelError::Value(msg) => PyValueError::new_err(msg),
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
    darnn::register(m)?;
    m.add("ShapeError", m.py().get_type::<ShapeError>())?;
    m.add("DTypeError", m.py().get_type::<DTypeError>())?;
    Ok(())
}
