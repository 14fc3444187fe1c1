//! What every binding shares: the option names parsed into kernel types, the QTC parameters,
//! and numpy outputs filled by a kernel with the GIL released. Failures are
//! [`KernelError`]s, turned into Python exceptions by the one adapter in `bindings/mod.rs`.

use numpy::{PyArrayMethods, PyReadonlyArray, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::error::{KernelError, KernelResult};
use crate::qtc::{Definition, QtcParams, Variant};

/// The variants the QTC encoder takes (QTC_BC included).
pub const ENCODER_VARIANTS: [Variant; 4] = [Variant::B, Variant::C1, Variant::C2, Variant::BC];
/// The variants of the radial-cluster window kernels (the single calculi).
pub const WINDOW_VARIANTS: [Variant; 3] = [Variant::B, Variant::C1, Variant::C2];

/// A dictionary name: "b", "c1", "c2" or "bc".
pub fn parse_dictionary(name: &str) -> KernelResult<Variant> {
    Variant::parse(name, &ENCODER_VARIANTS)
}

/// QTC parameters from the binding arguments. The values are checked by the Python wrappers
/// (`_validate.non_negative`); any f64 is safe for the kernels.
pub fn params(
    variant: Variant,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
    distance_threshold: f64,
) -> KernelResult<QtcParams> {
    Ok(QtcParams {
        variant,
        definition: Definition::parse(definition)?,
        threshold,
        angle_threshold,
        distance_threshold,
    })
}

/// QTC parameters of the window kernels: a single calculus, no distance threshold.
pub fn window_params(
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> KernelResult<QtcParams> {
    let variant = Variant::parse(variant, &WINDOW_VARIANTS)?;
    params(variant, definition, threshold, angle_threshold, 0.0)
}

/// Argument `name` as a read-only numpy array of `dtype` (numpy's name of `T`) and `D`'s
/// dimensions, or the errors every wrapper raises: `masi_fast.DTypeError` naming the
/// argument, the dtype expected and the one given (or the Python type, for a non-array),
/// `masi_fast.ShapeError` for the wrong number of dimensions.
pub fn array_arg<'py, T: numpy::Element, D: ndarray::Dimension>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    dtype: &str,
) -> PyResult<PyReadonlyArray<'py, T, D>> {
    if let Ok(arr) = obj.extract::<PyReadonlyArray<'py, T, D>>() {
        return Ok(arr);
    }
    // "a" fits: every binding's arrays have a fixed number of dimensions
    let dims = D::NDIM.map_or(String::new(), |n| format!("{n}-D "));
    let Ok(given) = obj.cast::<PyUntypedArray>() else {
        let kind = obj.get_type().name()?;
        return Err(super::DTypeError::new_err(format!(
            "{name} must be a {dims}numpy {dtype} array, got {kind}"
        )));
    };
    if D::NDIM.is_some_and(|n| n != given.ndim()) {
        return Err(KernelError::Shape(format!(
            "{name} must be a {dims}{dtype} array, got shape {}",
            crate::error::shape_str(given.shape())
        ))
        .into());
    }
    Err(super::DTypeError::new_err(format!(
        "{name} must be a {dims}{dtype} array, got dtype {}",
        given.dtype()
    )))
}

/// A zeroed output from `numpy.zeros`: large ones get transparent huge pages (far fewer page
/// faults than a fresh Rust allocation), and a request too large for memory raises
/// `MemoryError` instead of aborting.
pub fn numpy_zeros<'py, A: numpy::Element, D: ndarray::Dimension>(
    py: Python<'py>,
    shape: impl pyo3::IntoPyObject<'py>,
    dtype: &str,
) -> PyResult<Bound<'py, numpy::PyArray<A, D>>> {
    let zeros = py.import("numpy")?.call_method1("zeros", (shape, dtype));
    // numpy's ValueError for a shape whose bytes pass its index type (an empty axis beside a
    // huge one): the shapes here are never negative, so that is the one it can mean
    let zeros = zeros.map_err(|e| {
        if e.is_instance_of::<pyo3::exceptions::PyValueError>(py) {
            pyo3::exceptions::PyMemoryError::new_err(format!("the output: {}", e.value(py)))
        } else {
            e
        }
    })?;
    Ok(zeros.cast_into::<numpy::PyArray<A, D>>()?)
}

/// A new zeroed numpy array of `shape`, filled by `fill` on its flat (C-order) buffer with
/// the GIL released.
pub fn filled_by<'py, A, D>(
    py: Python<'py>,
    shape: impl pyo3::IntoPyObject<'py>,
    dtype: &str,
    fill: impl FnOnce(&mut [A]) -> KernelResult<()> + Send,
) -> PyResult<Bound<'py, numpy::PyArray<A, D>>>
where
    A: numpy::Element + Send,
    D: ndarray::Dimension,
{
    let out: Bound<'py, numpy::PyArray<A, D>> = numpy_zeros(py, shape, dtype)?;
    {
        let mut cells = out.readwrite();
        let cells = cells.as_slice_mut()?;
        py.detach(|| fill(cells))?;
    }
    Ok(out)
}

/// `Err(KernelError::Shape(message))` unless `ok`.
pub fn shape_check(ok: bool, message: impl FnOnce() -> String) -> KernelResult<()> {
    if ok {
        Ok(())
    } else {
        Err(KernelError::Shape(message()))
    }
}
