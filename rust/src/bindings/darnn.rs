//! Binding of the DA-RNN prediction kernel: a `Network` built once from a trained model's
//! exported weights (`masi_model.model.export`), then called per batch with the GIL released.
//! The Python side checks what a user passes; what stays here are the kernel's own shape checks.

use numpy::PyReadonlyArray4;
use numpy::{IntoPyArray, PyArray4, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBool;
use pyo3::types::PyDict;

use super::common::array_arg;
use crate::darnn::{Feedback, Mat, Network, Residual, Rule, Skip, Weights};
use crate::error::KernelError;

/// `weights[name]` as a float32 array of `D`'s dimensions (an error naming the entry).
fn entry<'py, D: ndarray::Dimension>(
    weights: &Bound<'py, PyDict>,
    name: &str,
) -> PyResult<numpy::PyReadonlyArray<'py, f32, D>> {
    let item = weights
        .get_item(name)?
        .ok_or_else(|| KernelError::Value(format!("weights: no {name:?} entry")))?;
    array_arg(&item, &format!("weights[{name:?}]"), "float32")
}

/// A count argument as a usize: a Python int, refused naming it when negative or past 64 bits
/// (PyO3's own conversion raises an `OverflowError` that names nothing).
fn count(value: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    if !value.is_instance_of::<pyo3::types::PyInt>() || value.is_instance_of::<PyBool>() {
        let kind = value.get_type().name()?;
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "{name} must be an int, got {kind}"
        )));
    }
    value
        .extract::<i64>()
        .ok()
        .and_then(|v| usize::try_from(v).ok())
        .ok_or_else(|| {
            KernelError::Value(format!("{name} must be a whole number >= 1, got {value}")).into()
        })
}

/// `skip_rows`'s (table, states) pairs as given.
type Pairs<'py> = Vec<(Bound<'py, PyAny>, Bound<'py, PyAny>)>;

/// `skip_rows` as (table, states) pairs, or a TypeError naming it (PyO3's own extraction names
/// neither the argument nor what it expects).
fn pairs<'py>(obj: Option<Bound<'py, PyAny>>) -> PyResult<Option<Pairs<'py>>> {
    let Some(obj) = obj else { return Ok(None) };
    let bad = || {
        pyo3::exceptions::PyTypeError::new_err(
            "skip_rows must be a list of (table, states) pairs of arrays",
        )
    };
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(bad());
    }
    let items: Vec<Bound<'py, PyAny>> = obj.extract().map_err(|_| bad())?;
    items
        .iter()
        .map(|item| item.extract().map_err(|_| bad()))
        .collect::<PyResult<Vec<_>>>()
        .map(Some)
}

/// An optional array argument (see [`array_arg`]).
fn optional<'py, T: numpy::Element, D: ndarray::Dimension>(
    obj: Option<&Bound<'py, PyAny>>,
    name: &str,
    dtype: &str,
) -> PyResult<Option<numpy::PyReadonlyArray<'py, T, D>>> {
    obj.map(|o| array_arg(o, name, dtype)).transpose()
}

fn matrix(weights: &Bound<'_, PyDict>, name: &str) -> PyResult<Mat> {
    let arr: PyReadonlyArray2<f32> = entry(weights, name)?;
    let a = arr.as_array();
    Ok(Mat::new(
        a.iter().copied().collect(),
        a.nrows(),
        a.ncols(),
        name,
    )?)
}

fn vector(weights: &Bound<'_, PyDict>, name: &str) -> PyResult<Vec<f32>> {
    let arr: PyReadonlyArray1<f32> = entry(weights, name)?;
    Ok(arr.as_array().to_vec())
}

fn weights_of(w: &Bound<'_, PyDict>) -> PyResult<Weights> {
    Ok(Weights {
        w_e: matrix(w, "w_e")?,
        u_e: matrix(w, "u_e")?,
        u_e_bias: vector(w, "u_e_bias")?,
        v_e: vector(w, "v_e")?,
        enc_ih: matrix(w, "enc_ih")?,
        enc_hh: matrix(w, "enc_hh")?,
        enc_bias: vector(w, "enc_bias")?,
        u_d: matrix(w, "u_d")?,
        u_d_bias: vector(w, "u_d_bias")?,
        w_d: matrix(w, "w_d")?,
        v_d: vector(w, "v_d")?,
        dec_prev: matrix(w, "dec_prev")?,
        dec_hh: matrix(w, "dec_hh")?,
        ctx: matrix(w, "ctx")?,
        ctx_bias: vector(w, "ctx_bias")?,
        out_d: matrix(w, "out_d")?,
    })
}

/// A trained DA-RNN's prediction path (see `masi_model.model.fast`).
#[pyclass(frozen, module = "masi_fast._masi_fast")]
struct DarnnKernel {
    net: Network,
}

#[pymethods]
impl DarnnKernel {
    /// `weights`: the named float32 matrices of `masi_model.model.export`; `feedback`:
    /// "coords" (with `residual` and `motion`), "dictionary" or "factored" (with `embedding`,
    /// the states' vectors (C or K, F)).
    #[new]
    #[pyo3(signature = (
        weights, history, n_series, feedback, residual="none", motion=false, heading=false,
        embedding=None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        weights: &Bound<'_, PyDict>,
        history: Bound<'_, PyAny>,
        n_series: Bound<'_, PyAny>,
        feedback: &str,
        residual: &str,
        motion: bool,
        heading: bool,
        embedding: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let w = weights_of(weights)?;
        let embedding: Option<PyReadonlyArray2<f32>> =
            optional(embedding.as_ref(), "embedding", "float32")?;
        let table = || {
            embedding
                .as_ref()
                .map(|e| {
                    let a = e.as_array();
                    Mat::new(
                        a.iter().copied().collect(),
                        a.nrows(),
                        a.ncols(),
                        "embedding",
                    )
                })
                .unwrap_or_else(|| {
                    Err(KernelError::Value(format!(
                        "feedback {feedback:?} needs embedding"
                    )))
                })
        };
        let fb = match feedback {
            "coords" => Feedback::Coords {
                residual: Residual::parse(residual)?,
                motion,
                heading,
            },
            "dictionary" => Feedback::Dictionary {
                embedding: table()?,
            },
            "factored" => Feedback::Factored { vectors: table()? },
            other => {
                return Err(KernelError::Value(format!(
                    "feedback must be 'coords', 'dictionary' or 'factored', got {other:?}"
                ))
                .into())
            }
        };
        Ok(DarnnKernel {
            net: Network::new(
                w,
                count(&history, "history")?,
                count(&n_series, "n_series")?,
                fb,
            )?,
        })
    }

    /// Predictions (B, future, n, out) float32 of `feats` (B, T_h, n, F) float32 (see
    /// `Network::forward` for `skip`, `start` and `velocity`); `skip_rows`, instead of `skip`:
    /// 1 or 2 pairs (table (C, out) float32, states (B, S, n) int64), the skip as table rows.
    #[pyo3(signature = (feats, future, skip=None, start=None, velocity=None, skip_rows=None))]
    #[allow(clippy::too_many_arguments)]
    fn forward<'py>(
        &self,
        py: Python<'py>,
        feats: Bound<'py, PyAny>,
        future: Bound<'py, PyAny>,
        skip: Option<Bound<'py, PyAny>>,
        start: Option<Bound<'py, PyAny>>,
        velocity: Option<Bound<'py, PyAny>>,
        skip_rows: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray4<f32>>> {
        let feats: PyReadonlyArray4<f32> = array_arg(&feats, "feats", "float32")?;
        let future = count(&future, "future")?;
        let start: Option<PyReadonlyArray3<f32>> = optional(start.as_ref(), "start", "float32")?;
        let velocity: Option<PyReadonlyArray3<f32>> =
            optional(velocity.as_ref(), "velocity", "float32")?;
        let start = match (&start, &velocity) {
            (Some(p), Some(v)) => Some((p.as_array(), v.as_array())),
            (None, None) => None,
            _ => {
                return Err(
                    KernelError::Value("give both start and velocity, or neither".into()).into(),
                )
            }
        };
        let skip = SkipArg::extract(skip, pairs(skip_rows)?)?;
        let (f, sk) = (feats.as_array(), skip.view());
        let net = &self.net;
        let out = py.detach(|| net.forward(f, sk, start, future))?;
        Ok(out.into_pyarray(py))
    }

    /// A factored QTC output's scores (B, future, n, K) float32 as `forward` makes them, with
    /// every row decoded by `rule` ("argmax" or "min_distance") on the kernel's threads:
    /// (scores, states (B, future, n) int64, their log p float32), `decode_factored`'s values.
    #[pyo3(signature = (feats, future, rule, skip=None, skip_rows=None))]
    fn forward_decoded<'py>(
        &self,
        py: Python<'py>,
        feats: Bound<'py, PyAny>,
        future: Bound<'py, PyAny>,
        rule: &str,
        skip: Option<Bound<'py, PyAny>>,
        skip_rows: Option<Bound<'py, PyAny>>,
    ) -> PyResult<DecodedScores<'py>> {
        let rule = Rule::parse(rule)?;
        let feats: PyReadonlyArray4<f32> = array_arg(&feats, "feats", "float32")?;
        let future = count(&future, "future")?;
        let skip = SkipArg::extract(skip, pairs(skip_rows)?)?;
        let (f, sk) = (feats.as_array(), skip.view());
        let net = &self.net;
        let (scores, states, log_p) = py.detach(|| net.forward_decoded(f, sk, future, rule))?;
        Ok((
            scores.into_pyarray(py),
            states.into_pyarray(py),
            log_p.into_pyarray(py),
        ))
    }

    /// F^ts's positions (B, future, n, 2) float32 from coordinates `x` (B, T_h, n, 2) float32
    /// and `mask` (B, T_h, n) bool, inputs and heading frame made in the kernel.
    fn forward_coords<'py>(
        &self,
        py: Python<'py>,
        x: Bound<'py, PyAny>,
        mask: Bound<'py, PyAny>,
        future: Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray4<f32>>> {
        let x: PyReadonlyArray4<f32> = array_arg(&x, "x", "float32")?;
        let mask: PyReadonlyArray3<bool> = array_arg(&mask, "mask", "bool")?;
        let future = count(&future, "future")?;
        let (x, mask) = (x.as_array(), mask.as_array());
        let net = &self.net;
        let out = py.detach(|| net.forward_coords(x, mask, future))?;
        Ok(out.into_pyarray(py))
    }
}

/// What `forward_decoded` returns: scores, states and their log-probabilities.
type DecodedScores<'py> = (
    Bound<'py, PyArray4<f32>>,
    Bound<'py, numpy::PyArray3<i64>>,
    Bound<'py, numpy::PyArray3<f32>>,
);

/// A forward pass's skip as given: a dense array, table rows, or none.
enum SkipArg<'py> {
    None,
    Dense(PyReadonlyArray4<'py, f32>),
    Rows(Vec<SkipPart<'py>>),
}

impl<'py> SkipArg<'py> {
    fn extract(skip: Option<Bound<'py, PyAny>>, skip_rows: Option<Pairs<'py>>) -> PyResult<Self> {
        match (skip, skip_rows) {
            (Some(_), Some(_)) => {
                Err(KernelError::Value("give skip or skip_rows, not both".into()).into())
            }
            (Some(k), None) => Ok(SkipArg::Dense(array_arg(&k, "skip", "float32")?)),
            (None, Some(parts)) => Ok(SkipArg::Rows(skip_parts(&parts)?)),
            (None, None) => Ok(SkipArg::None),
        }
    }

    /// The kernel's view of it (a table read where it lies; copied only if not contiguous).
    fn view(&self) -> Option<Skip<'_>> {
        match self {
            SkipArg::None => None,
            SkipArg::Dense(k) => Some(Skip::Dense(k.as_array())),
            SkipArg::Rows(parts) => Some(Skip::Rows(
                parts
                    .iter()
                    .map(|(table, values, states)| {
                        // C order only (a Fortran-ordered table's slice would be its columns)
                        let values = values.as_deref().or_else(|| table.as_array().to_slice());
                        (
                            values.unwrap_or_default(),
                            table.as_array().ncols(),
                            states.as_array(),
                        )
                    })
                    .collect(),
            )),
        }
    }
}

/// `skip_rows`' pairs as arrays: (table (C, O) float32, a contiguous copy of its values when
/// it is not contiguous itself, states (B, S, n) int64).
type SkipPart<'py> = (
    PyReadonlyArray2<'py, f32>,
    Option<Vec<f32>>,
    PyReadonlyArray3<'py, i64>,
);

fn skip_parts<'py>(
    parts: &[(Bound<'py, PyAny>, Bound<'py, PyAny>)],
) -> PyResult<Vec<SkipPart<'py>>> {
    parts
        .iter()
        .map(|(table, states)| {
            let table: PyReadonlyArray2<f32> = array_arg(table, "a skip_rows table", "float32")?;
            let states = array_arg(states, "skip_rows states", "int64")?;
            let view = table.as_array();
            let copy = (!view.is_standard_layout()).then(|| view.iter().copied().collect());
            Ok((table, copy, states))
        })
        .collect()
}

/// What `decode_factored` returns: states and their log-probabilities.
type Decoded<'py> = (
    Bound<'py, numpy::PyArray1<i64>>,
    Bound<'py, numpy::PyArray1<f32>>,
);

/// (states (N,) int64, log p(state) (N,) float32) of the factored QTC output's `scores`
/// (N, 3m + 1) float32 by `rule` ("argmax" or "min_distance").
#[pyfunction]
fn decode_factored<'py>(
    py: Python<'py>,
    scores: Bound<'py, PyAny>,
    rule: &str,
) -> PyResult<Decoded<'py>> {
    let rule = Rule::parse(rule)?;
    let scores: PyReadonlyArray2<f32> = array_arg(&scores, "scores", "float32")?;
    let s = scores.as_array();
    let (states, log_p) = py.detach(|| crate::darnn::decode_factored(s, rule))?;
    Ok((states.into_pyarray(py), log_p.into_pyarray(py)))
}

/// The number of threads the kernels split their work over (rayon's pool: the cores, or
/// `RAYON_NUM_THREADS`).
#[pyfunction]
fn thread_count() -> usize {
    rayon::current_num_threads()
}

/// The vector instructions the DA-RNN kernel runs with now: "plain", "avx2" or "avx512".
#[pyfunction]
fn instruction_set() -> &'static str {
    crate::darnn::isa().name()
}

/// Keeps the DA-RNN kernel to at most `widest` ("plain", "avx2" or "avx512"; the CPU's own
/// limit still holds), for the whole process; the level now used.
#[pyfunction]
fn limit_instruction_set(widest: &str) -> PyResult<&'static str> {
    use crate::darnn::{cap_isa, isa, Isa};
    let level = Isa::parse(widest).ok_or_else(|| {
        PyValueError::new_err(format!(
            "widest must be 'plain', 'avx2' or 'avx512', got {widest:?}"
        ))
    })?;
    cap_isa(level);
    Ok(isa().name())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<DarnnKernel>()?;
    m.add_function(wrap_pyfunction!(thread_count, m)?)?;
    m.add_function(wrap_pyfunction!(instruction_set, m)?)?;
    m.add_function(wrap_pyfunction!(limit_instruction_set, m)?)?;
    m.add_function(wrap_pyfunction!(decode_factored, m)?)?;
    Ok(())
}
