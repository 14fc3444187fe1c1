//! Bindings of what QSRlib users expect beyond per-step states: state chains (validated
//! and/or collapsed) and the legal transitions of a dictionary. (QTC_BC is encoded by
//! `bindings::qtc::encode` like the other variants.)

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;

use super::common::{numpy_zeros, parse_dictionary};
use crate::chain::{self, ChainOptions};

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
    let offsets = py.detach(|| chain::offsets(&lengths))?;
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
    m.add_function(wrap_pyfunction!(qtc_chains, m)?)?;
    m.add_function(wrap_pyfunction!(legal_transitions, m)?)?;
    m.add("NO_SYMBOL", crate::bc::NO_SYMBOL)?;
    Ok(())
}
