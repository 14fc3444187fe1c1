//! Bindings of the QTC kernels: the one encoder, dictionary indices <-> symbols and the
//! conceptual distance. The Python wrapper (`masi_fast/qtc.py`) converts dtypes and checks the
//! user-facing arguments; what stays here is what a kernel needs to run safely (shapes, pair
//! columns, option names), as [`KernelError`]s.

use numpy::{
    IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyReadonlyArrayDyn,
};
use pyo3::prelude::*;

use super::common::{filled_by, params, parse_dictionary, shape_check, ENCODER_VARIANTS};
use crate::error::{shape_str, KernelError};
use crate::qtc::{self, EncodeOptions, Output, Pairs, Variant};

/// The QTC states of every ordered pair of `tracks` (T, N, 2), or of the (P, 2) `pairs`:
/// int8 symbols (T, N, N, m) / (T, P, m), or with `indices` uint16 dictionary indices
/// (T, N, N) / (T, P). `distance_threshold` is QTC_BC's ("bc") only.
#[pyfunction]
#[pyo3(signature = (
    tracks, pairs, variant, definition, threshold, angle_threshold, distance_threshold, indices
))]
#[allow(clippy::too_many_arguments)]
fn encode<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    pairs: Option<PyReadonlyArray2<'py, i64>>,
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
    distance_threshold: f64,
    indices: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let variant = Variant::parse(variant, &ENCODER_VARIANTS)?;
    let params = params(
        variant,
        definition,
        threshold,
        angle_threshold,
        distance_threshold,
    )?;
    let view = tracks.as_array();
    let (t_len, n) = qtc::check_tracks(&view, "tracks")?;
    let list = match &pairs {
        Some(p) => Some(qtc::pair_list(p.as_array(), n)?),
        None => None,
    };
    let opts = EncodeOptions {
        params,
        pairs: list.as_deref().map_or(Pairs::All, Pairs::Listed),
    };
    let shape = opts.shape(t_len, n, !indices);
    if variant == Variant::BC && !indices {
        // The indices first, in numpy too (huge pages; MemoryError when too large), then
        // their symbols: what qtc::encode does with a scratch vector, without its page faults.
        let states =
            filled_by::<u16, ndarray::IxDyn>(py, opts.shape(t_len, n, false), "uint16", |c| {
                qtc::encode(view, &opts, Output::Indices(c))
            })?;
        let states = states.readonly();
        let flat = states.as_slice()?;
        let out = filled_by::<i8, ndarray::IxDyn>(py, shape, "int8", |cells| {
            crate::bc::symbols_into(flat, cells);
            Ok(())
        })?;
        return Ok(out.into_any());
    }
    Ok(if indices {
        filled_by::<u16, ndarray::IxDyn>(py, shape, "uint16", |cells| {
            qtc::encode(view, &opts, Output::Indices(cells))
        })?
        .into_any()
    } else {
        filled_by::<i8, ndarray::IxDyn>(py, shape, "int8", |cells| {
            qtc::encode(view, &opts, Output::Symbols(cells))
        })?
        .into_any()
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
    let m = view.shape().last().copied();
    let variant = match variant {
        Some(name) => parse_dictionary(name)?,
        None => m.and_then(Variant::from_symbols).ok_or_else(|| {
            KernelError::Shape(format!(
                "symbols must have a last axis of 2, 4 or 6 symbols (b, c1, c2), got shape {}",
                shape_str(view.shape())
            ))
        })?,
    };
    shape_check(m == Some(variant.symbols()), || {
        format!(
            "symbols of variant '{}' must have a last axis of {}, got shape {}",
            variant.name(),
            variant.symbols(),
            shape_str(view.shape())
        )
    })?;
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
    shape_check(a.shape() == b.shape(), || {
        format!(
            "a and b must have the same shape, got {} and {}",
            shape_str(a.shape()),
            shape_str(b.shape())
        )
    })?;
    let top = variant.real_states();
    let out = py.detach(|| {
        for (name, arr) in [("a", &a), ("b", &b)] {
            if arr.iter().any(|&v| v > top) {
                return Err(KernelError::Value(format!(
                    "{name} holds indices outside 0..{top} of the {} dictionary",
                    variant.name()
                )));
            }
        }
        Ok(qtc::conceptual_distance(a, b, variant, masked))
    })?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(encode, m)?)?;
    m.add_function(wrap_pyfunction!(qtc_index, m)?)?;
    m.add_function(wrap_pyfunction!(qtc_symbols, m)?)?;
    m.add_function(wrap_pyfunction!(conceptual_distance, m)?)?;
    m.add("IMPOSSIBLE", qtc::IMPOSSIBLE)?;
    Ok(())
}
