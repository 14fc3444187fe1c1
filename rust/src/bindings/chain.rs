//! Bindings of what QSRlib users expect beyond per-step states: QTC_BC encoding, state chains
//! (validated and/or collapsed) and the legal transitions of a dictionary.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::qtc::{check_pairs, check_tracks, filled_by, numpy_zeros, params, parse_dictionary};
use crate::bc;
use crate::chain::{self, ChainOptions};
use crate::qtc::{self, QtcParams, Variant};

/// QTC_BC parameters: the C1 options plus the distance threshold.
fn bc_params(
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
    distance_threshold: f64,
) -> PyResult<QtcParams> {
    if !(distance_threshold >= 0.0 && distance_threshold.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "distance_threshold must be a finite number >= 0, got {distance_threshold}"
        )));
    }
    Ok(QtcParams {
        variant: Variant::BC,
        distance_threshold,
        ..params("c1", definition, threshold, angle_threshold)?
    })
}

/// QTC_BC indices into a new numpy array: (T, N, N) for every ordered pair, or (T, P) for
/// the (P, 2) `pairs`.
fn bc_indices<'py>(
    py: Python<'py>,
    tracks: &PyReadonlyArray3<'py, f64>,
    pairs: Option<PyReadonlyArray2<'py, i64>>,
    p: &QtcParams,
) -> PyResult<Bound<'py, PyArrayDyn<u16>>> {
    let view = tracks.as_array();
    check_tracks(&view)?;
    let (t_len, n, _) = view.dim();
    match pairs {
        None => filled_by(py, vec![t_len, n, n], "uint16", |cells| {
            qtc::encode_all_indices_into(view, p, cells)
        }),
        Some(pairs) => {
            let checked = check_pairs(pairs.as_array(), n)?;
            filled_by(py, vec![t_len, checked.dim().0], "uint16", |cells| {
                qtc::encode_pairs_indices_into(view, checked.view(), p, cells)
            })
        }
    }
}

/// QTC_BC dictionary indices (uint16): (T, N, N) for every ordered pair, or (T, P) for the
/// (P, 2) `pairs`.
#[pyfunction]
#[pyo3(signature = (tracks, pairs, definition, threshold, angle_threshold, distance_threshold))]
fn encode_bc_indices<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    pairs: Option<PyReadonlyArray2<'py, i64>>,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
    distance_threshold: f64,
) -> PyResult<Bound<'py, PyArrayDyn<u16>>> {
    let p = bc_params(definition, threshold, angle_threshold, distance_threshold)?;
    bc_indices(py, &tracks, pairs, &p)
}

/// QTC_BC symbols (int8, 4 per state, q3 = q4 = NO_SYMBOL in B mode): (T, N, N, 4) or
/// (T, P, 4). The indices come first, in a numpy array too (so that a scene too large for
/// memory raises MemoryError).
#[pyfunction]
#[pyo3(signature = (tracks, pairs, definition, threshold, angle_threshold, distance_threshold))]
fn encode_bc<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    pairs: Option<PyReadonlyArray2<'py, i64>>,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
    distance_threshold: f64,
) -> PyResult<Bound<'py, PyArrayDyn<i8>>> {
    let p = bc_params(definition, threshold, angle_threshold, distance_threshold)?;
    let indices = bc_indices(py, &tracks, pairs, &p)?;
    let mut shape = indices.shape().to_vec();
    shape.push(4);
    let indices = indices.readonly();
    let flat = indices.as_slice()?;
    filled_by(py, shape, "int8", |cells| bc::symbols_into(flat, cells))
}

type ChainArrays<'py> = (
    Bound<'py, PyArray1<u16>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

/// The chain of every column of `indices` (T, P), laid end to end: (states, first, last,
/// offsets); chain p is `states[offsets[p]:offsets[p + 1]]`.
#[pyfunction]
#[pyo3(signature = (indices, variant, validate, collapse))]
fn qtc_chains<'py>(
    py: Python<'py>,
    indices: PyReadonlyArray2<'py, u16>,
    variant: &str,
    validate: bool,
    collapse: bool,
) -> PyResult<ChainArrays<'py>> {
    let variant = parse_dictionary(variant)?;
    let view = indices.as_array();
    let opts = ChainOptions { validate, collapse };
    let lengths = py.detach(|| chain::chain_lengths(view, variant, opts))?;
    let offsets = chain::offsets(&lengths);
    let total = offsets[lengths.len()] as usize;
    // Three numpy outputs, filled together by the second pass with the GIL released.
    let states: Bound<'py, PyArray1<u16>> = numpy_zeros(py, total, "uint16")?;
    let first: Bound<'py, PyArray1<i64>> = numpy_zeros(py, total, "int64")?;
    let last: Bound<'py, PyArray1<i64>> = numpy_zeros(py, total, "int64")?;
    {
        let (mut s, mut f, mut l) = (states.readwrite(), first.readwrite(), last.readwrite());
        let (s, f, l) = (s.as_slice_mut()?, f.as_slice_mut()?, l.as_slice_mut()?);
        py.detach(|| chain::chains_into(view, variant, opts, &offsets, s, f, l));
    }
    Ok((states, first, last, offsets.into_pyarray(py)))
}

/// (S, S) bool: whether the transition from state a (row) to b (column) is legal.
#[pyfunction]
fn legal_transitions<'py>(py: Python<'py>, variant: &str) -> PyResult<Bound<'py, PyArray2<bool>>> {
    let variant = parse_dictionary(variant)?;
    Ok(py.detach(|| chain::legal_matrix(variant)).into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(encode_bc_indices, m)?)?;
    m.add_function(wrap_pyfunction!(encode_bc, m)?)?;
    m.add_function(wrap_pyfunction!(qtc_chains, m)?)?;
    m.add_function(wrap_pyfunction!(legal_transitions, m)?)?;
    m.add("NO_SYMBOL", crate::bc::NO_SYMBOL)?;
    Ok(())
}
