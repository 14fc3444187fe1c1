//! Bindings of the QTC kernels. The Python wrapper (`masi_fast/qtc.py`) converts dtypes and
//! checks shapes first; these functions still refuse what would make a kernel misbehave.

use ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray2, PyArray3, PyArray4, PyArrayDyn, PyArrayMethods, PyReadonlyArray2,
    PyReadonlyArray3, PyReadonlyArrayDyn,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::error::KernelError;
use crate::qtc::{self, Definition, QtcParams, Variant};

/// The variant named `name` among `among`, or a `ValueError` listing their names.
fn parse_among(name: &str, among: &[Variant]) -> PyResult<Variant> {
    among
        .iter()
        .copied()
        .find(|v| v.name() == name)
        .ok_or_else(|| {
            let names: Vec<String> = among.iter().map(|v| format!("'{}'", v.name())).collect();
            PyValueError::new_err(format!(
                "variant must be one of {}, got {name:?}",
                names.join(", ")
            ))
        })
}

/// An encoder variant: "b", "c1" or "c2" (QTC_BC has its own bindings in `bindings::chain`).
pub fn parse_variant(name: &str) -> PyResult<Variant> {
    parse_among(name, &[Variant::B, Variant::C1, Variant::C2])
}

/// A dictionary name: the encoder variants and "bc" (QTC_BC, see `bindings::chain`).
pub fn parse_dictionary(name: &str) -> PyResult<Variant> {
    parse_among(name, &[Variant::B, Variant::C1, Variant::C2, Variant::BC])
}

fn parse_definition(name: &str) -> PyResult<Definition> {
    match name {
        "paper" => Ok(Definition::Paper),
        "qsrlib" => Ok(Definition::Qsrlib),
        other => Err(PyValueError::new_err(format!(
            "definition must be 'paper' or 'qsrlib', got {other:?}"
        ))),
    }
}

pub fn params(
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> PyResult<QtcParams> {
    if !(threshold >= 0.0 && threshold.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "threshold must be a finite number >= 0, got {threshold}"
        )));
    }
    if !(angle_threshold >= 0.0 && angle_threshold.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "angle_threshold must be a finite number >= 0 (radians), got {angle_threshold}"
        )));
    }
    Ok(QtcParams {
        variant: parse_variant(variant)?,
        definition: parse_definition(definition)?,
        threshold,
        angle_threshold,
        distance_threshold: 0.0, // QTC_BC only
    })
}

/// (T, N, 2) with finite coordinates or NaN (shared with the cluster bindings).
pub fn check_tracks(tracks: &ndarray::ArrayView3<f64>) -> PyResult<()> {
    if tracks.dim().2 != 2 {
        return Err(PyValueError::new_err(format!(
            "tracks must have shape (T, N, 2), got {:?}",
            tracks.shape()
        )));
    }
    if tracks.iter().any(|v| v.is_infinite()) {
        return Err(PyValueError::new_err(
            "tracks must hold finite coordinates or NaN, found inf",
        ));
    }
    Ok(())
}

/// A zeroed output from `numpy.zeros`: large ones get transparent huge pages (far fewer page
/// faults than a fresh Rust allocation), and a request too large for memory raises
/// `MemoryError` instead of aborting.
pub(super) fn numpy_zeros<'py, A: numpy::Element, D: ndarray::Dimension>(
    py: Python<'py>,
    shape: impl pyo3::IntoPyObject<'py>,
    dtype: &str,
) -> PyResult<Bound<'py, numpy::PyArray<A, D>>> {
    let out = py
        .import("numpy")?
        .call_method1("zeros", (shape, dtype))?
        .cast_into::<numpy::PyArray<A, D>>()?;
    Ok(out)
}

/// A new zeroed numpy array of `shape`, filled by `fill` on its flat (C-order) buffer with
/// the GIL released.
pub(super) fn filled_by<'py, A, D>(
    py: Python<'py>,
    shape: impl pyo3::IntoPyObject<'py>,
    dtype: &str,
    fill: impl FnOnce(&mut [A]) + Send,
) -> PyResult<Bound<'py, numpy::PyArray<A, D>>>
where
    A: numpy::Element + Send,
    D: ndarray::Dimension,
{
    let out: Bound<'py, numpy::PyArray<A, D>> = numpy_zeros(py, shape, dtype)?;
    {
        let mut cells = out.readwrite();
        let cells = cells.as_slice_mut()?;
        py.detach(|| fill(cells));
    }
    Ok(out)
}

/// All ordered pairs: int8 symbols (T, N, N, m).
#[pyfunction]
#[pyo3(signature = (tracks, variant, definition, threshold, angle_threshold))]
fn encode_all<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> PyResult<Bound<'py, PyArray4<i8>>> {
    let p = params(variant, definition, threshold, angle_threshold)?;
    let view = tracks.as_array();
    check_tracks(&view)?;
    let (t_len, n, _) = view.dim();
    let shape = (t_len, n, n, p.variant.symbols());
    filled_by(py, shape, "int8", |cells| {
        qtc::encode_all_into(view, &p, cells)
    })
}

/// All ordered pairs: dictionary indices (T, N, N) as uint16.
#[pyfunction]
#[pyo3(signature = (tracks, variant, definition, threshold, angle_threshold))]
fn encode_all_indices<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> PyResult<Bound<'py, PyArray3<u16>>> {
    let p = params(variant, definition, threshold, angle_threshold)?;
    let view = tracks.as_array();
    check_tracks(&view)?;
    let (t_len, n, _) = view.dim();
    filled_by(py, (t_len, n, n), "uint16", |cells| {
        qtc::encode_all_indices_into(view, &p, cells)
    })
}

/// Validated (P, 2) agent columns of `pairs`.
pub(super) fn check_pairs(
    pairs: ndarray::ArrayView2<i64>,
    n_agents: usize,
) -> PyResult<Array2<usize>> {
    if pairs.dim().1 != 2 {
        return Err(PyValueError::new_err(format!(
            "pairs must have shape (P, 2), got {:?}",
            pairs.shape()
        )));
    }
    let n = n_agents as i64;
    let mut checked = Array2::<usize>::zeros(pairs.dim());
    for ((i, j), &v) in pairs.indexed_iter() {
        if !(0..n).contains(&v) {
            return Err(PyValueError::new_err(format!(
                "pairs[{i}, {j}] = {v} is not an agent column (tracks has N = {n})"
            )));
        }
        checked[[i, j]] = v as usize;
    }
    Ok(checked)
}

/// Listed pairs (P, 2) of agent columns: int8 symbols (T, P, m).
#[pyfunction]
#[pyo3(signature = (tracks, pairs, variant, definition, threshold, angle_threshold))]
fn encode_pairs<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    pairs: PyReadonlyArray2<'py, i64>,
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> PyResult<Bound<'py, PyArray3<i8>>> {
    let p = params(variant, definition, threshold, angle_threshold)?;
    let view = tracks.as_array();
    check_tracks(&view)?;
    let checked = check_pairs(pairs.as_array(), view.dim().1)?;
    let shape = (view.dim().0, checked.dim().0, p.variant.symbols());
    filled_by(py, shape, "int8", |cells| {
        qtc::encode_pairs_into(view, checked.view(), &p, cells)
    })
}

/// Listed pairs (P, 2) of agent columns: dictionary indices (T, P) as uint16.
#[pyfunction]
#[pyo3(signature = (tracks, pairs, variant, definition, threshold, angle_threshold))]
fn encode_pairs_indices<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    pairs: PyReadonlyArray2<'py, i64>,
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> PyResult<Bound<'py, PyArray2<u16>>> {
    let p = params(variant, definition, threshold, angle_threshold)?;
    let view = tracks.as_array();
    check_tracks(&view)?;
    let checked = check_pairs(pairs.as_array(), view.dim().1)?;
    let shape = (view.dim().0, checked.dim().0);
    filled_by(py, shape, "uint16", |cells| {
        qtc::encode_pairs_indices_into(view, checked.view(), &p, cells)
    })
}

/// Dictionary indices of symbols whose last axis holds the m symbols (the variant read from
/// m unless given).
#[pyfunction]
#[pyo3(signature = (symbols, variant=None))]
fn qtc_index<'py>(
    py: Python<'py>,
    symbols: PyReadonlyArrayDyn<'py, i8>,
    variant: Option<&str>,
) -> PyResult<Bound<'py, PyArrayDyn<u16>>> {
    let view = symbols.as_array();
    let m = if view.ndim() == 0 {
        0
    } else {
        view.shape()[view.ndim() - 1]
    };
    let variant = match variant {
        Some(name) => parse_dictionary(name)?,
        None => Variant::from_symbols(m).ok_or_else(|| {
            PyValueError::new_err(format!(
                "symbols must have a last axis of 2, 4 or 6 (b, c1, c2), got shape {:?}",
                view.shape()
            ))
        })?,
    };
    if view.ndim() == 0 || m != variant.symbols() {
        return Err(PyValueError::new_err(format!(
            "symbols of variant {:?} must have a last axis of {}, got shape {:?}",
            variant.name(),
            variant.symbols(),
            view.shape()
        )));
    }
    Ok(py
        .detach(|| qtc::indices_of(view, variant))?
        .into_pyarray(py))
}

/// Symbols (..., m) of dictionary indices.
#[pyfunction]
fn qtc_symbols<'py>(
    py: Python<'py>,
    indices: PyReadonlyArrayDyn<'py, i64>,
    variant: &str,
) -> PyResult<Bound<'py, PyArrayDyn<i8>>> {
    let variant = parse_dictionary(variant)?;
    let view = indices.as_array();
    Ok(py
        .detach(|| qtc::symbols_of(view, variant))?
        .into_pyarray(py))
}

/// Element-wise conceptual distance of two uint16 index arrays of the same shape.
#[pyfunction]
#[pyo3(signature = (a, b, variant, masked))]
fn conceptual_distance<'py>(
    py: Python<'py>,
    a: PyReadonlyArrayDyn<'py, u16>,
    b: PyReadonlyArrayDyn<'py, u16>,
    variant: &str,
    masked: bool,
) -> PyResult<Bound<'py, PyArrayDyn<u16>>> {
    let variant = parse_dictionary(variant)?;
    let (a, b) = (a.as_array(), b.as_array());
    if a.shape() != b.shape() {
        return Err(PyValueError::new_err(format!(
            "a and b must have the same shape, got {:?} and {:?}",
            a.shape(),
            b.shape()
        )));
    }
    let limit = variant.real_states();
    let out = py.detach(|| {
        for (name, arr) in [("a", &a), ("b", &b)] {
            if let Some(bad) = arr.iter().find(|&&v| v > limit) {
                return Err(KernelError::Value(format!(
                    "{name} holds index {bad}, outside 0..={limit} (the {} dictionary)",
                    variant.name()
                )));
            }
        }
        Ok(qtc::conceptual_distance(a, b, variant, masked))
    })?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(encode_all, m)?)?;
    m.add_function(wrap_pyfunction!(encode_all_indices, m)?)?;
    m.add_function(wrap_pyfunction!(encode_pairs, m)?)?;
    m.add_function(wrap_pyfunction!(encode_pairs_indices, m)?)?;
    m.add_function(wrap_pyfunction!(qtc_index, m)?)?;
    m.add_function(wrap_pyfunction!(qtc_symbols, m)?)?;
    m.add_function(wrap_pyfunction!(conceptual_distance, m)?)?;
    m.add("IMPOSSIBLE", qtc::IMPOSSIBLE)?;
    Ok(())
}
