//! Bindings of the cluster / sample kernels. The Python wrapper (`masi_fast/samples.py`)
//! converts dtypes and checks arguments first; these functions still refuse anything that
//! would make a kernel index out of bounds.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyReadonlyArray4,
};
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;

use super::qtc::{check_tracks, params};
use crate::cluster::{self, Membership, SampleSpec};

fn check_radius(radius: f64) -> PyResult<()> {
    if !(radius > 0.0 && radius.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "radius must be a finite number > 0 (metres), got {radius}"
        )));
    }
    Ok(())
}

/// history >= 1, future >= 1 and their sum (the window) without overflow; returns the window.
fn check_lengths(history: usize, future: usize) -> PyResult<usize> {
    if history < 1 || future < 1 {
        return Err(PyValueError::new_err(format!(
            "history and future must be >= 1 step, got history={history}, future={future}"
        )));
    }
    history.checked_add(future).ok_or_else(|| {
        PyValueError::new_err(format!(
            "history + future overflows: history={history}, future={future}"
        ))
    })
}

/// (ego, start, members) of every sample of a scene.
#[pyfunction]
#[pyo3(signature = (tracks, is_static, radius, history, future, stride, max_members, membership))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn build_samples<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    is_static: PyReadonlyArray1<'py, bool>,
    radius: f64,
    history: usize,
    future: usize,
    stride: usize,
    max_members: Option<usize>,
    membership: &str,
) -> PyResult<(
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<i64>>,
)> {
    let view = tracks.as_array();
    check_tracks(&view)?;
    check_radius(radius)?;
    let window = check_lengths(history, future)?;
    let (t_len, n, _) = view.dim();
    if window > t_len {
        return Err(PyValueError::new_err(format!(
            "the window history + future = {window} steps is longer than the scene (T = {t_len})"
        )));
    }
    if stride < 1 {
        return Err(PyValueError::new_err("stride must be >= 1"));
    }
    if max_members == Some(0) {
        return Err(PyValueError::new_err("max_members (n*) must be >= 1"));
    }
    let is_static = is_static.as_array();
    if is_static.len() != n {
        return Err(PyValueError::new_err(format!(
            "static must have shape (N,) = ({n},), got ({},)",
            is_static.len()
        )));
    }
    let membership = match membership {
        "history" => Membership::History,
        "window" => Membership::Window,
        other => {
            return Err(PyValueError::new_err(format!(
                "membership must be 'history' or 'window', got {other:?}"
            )))
        }
    };
    let spec = SampleSpec {
        radius,
        history,
        future,
        stride,
        max_members,
        membership,
    };
    let out = py
        .detach(|| cluster::build_samples(view, is_static, &spec))
        .map_err(PyMemoryError::new_err)?;
    Ok((
        out.ego.into_pyarray(py),
        out.start.into_pyarray(py),
        out.members.into_pyarray(py),
    ))
}

fn rows_of(rows: &ndarray::ArrayView1<i64>) -> PyResult<Vec<usize>> {
    rows.iter()
        .map(|&r| {
            usize::try_from(r).map_err(|_| {
                PyValueError::new_err(format!("rows holds {r}: sample indices must be >= 0"))
            })
        })
        .collect()
}

/// The scene, the window lengths and the listed rows of the sample arrays, checked for the
/// window kernels (every column and window inside the scene).
fn checked_samples<'a>(
    tracks: &ndarray::ArrayView3<f64>,
    ego: ndarray::ArrayView1<'a, i64>,
    start: ndarray::ArrayView1<'a, i64>,
    members: ndarray::ArrayView2<'a, i64>,
    history: usize,
    future: usize,
    rows: ndarray::ArrayView1<i64>,
) -> PyResult<Vec<cluster::SampleRef<'a>>> {
    check_tracks(tracks)?;
    check_lengths(history, future)?;
    let (t_len, n, _) = tracks.dim();
    let rows = rows_of(&rows)?;
    cluster::check_samples(ego, start, members, &rows, t_len, n, history, future)
        .map_err(PyValueError::new_err)
}

/// Relative coordinates (B, W, 1 + n*, 2) of the listed samples.
#[pyfunction]
#[pyo3(signature = (tracks, ego, start, members, history, future, rows))]
#[allow(clippy::too_many_arguments)]
fn coord_windows<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    ego: PyReadonlyArray1<'py, i64>,
    start: PyReadonlyArray1<'py, i64>,
    members: PyReadonlyArray2<'py, i64>,
    history: usize,
    future: usize,
    rows: PyReadonlyArray1<'py, i64>,
) -> PyResult<Bound<'py, PyArray4<f64>>> {
    let view = tracks.as_array();
    let members = members.as_array();
    let smp = checked_samples(
        &view,
        ego.as_array(),
        start.as_array(),
        members,
        history,
        future,
        rows.as_array(),
    )?;
    let n_star = members.dim().1;
    let out = py
        .detach(|| cluster::coord_windows(view, &smp, history, future, n_star))
        .map_err(PyMemoryError::new_err)?;
    Ok(out.into_pyarray(py))
}

/// QTC indices (B, W, n*) of the listed samples.
#[pyfunction]
#[pyo3(signature = (tracks, ego, start, members, history, future, rows, radius, variant,
                    definition, threshold, angle_threshold))]
#[allow(clippy::too_many_arguments)]
fn qtc_windows<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    ego: PyReadonlyArray1<'py, i64>,
    start: PyReadonlyArray1<'py, i64>,
    members: PyReadonlyArray2<'py, i64>,
    history: usize,
    future: usize,
    rows: PyReadonlyArray1<'py, i64>,
    radius: f64,
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> PyResult<Bound<'py, PyArray3<u16>>> {
    let p = params(variant, definition, threshold, angle_threshold)?;
    check_radius(radius)?;
    let view = tracks.as_array();
    let members = members.as_array();
    let smp = checked_samples(
        &view,
        ego.as_array(),
        start.as_array(),
        members,
        history,
        future,
        rows.as_array(),
    )?;
    let n_star = members.dim().1;
    let out = py
        .detach(|| cluster::qtc_windows(view, &smp, history, future, n_star, radius, &p))
        .map_err(PyMemoryError::new_err)?;
    Ok(out.into_pyarray(py))
}

/// QTC indices (B, T-1, n*) of coordinate windows (B, T, 1 + n*, 2).
#[pyfunction]
#[pyo3(signature = (coords, radius, variant, definition, threshold, angle_threshold))]
fn qtc_from_coords<'py>(
    py: Python<'py>,
    coords: PyReadonlyArray4<'py, f64>,
    radius: f64,
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> PyResult<Bound<'py, PyArray3<u16>>> {
    let p = params(variant, definition, threshold, angle_threshold)?;
    check_radius(radius)?;
    let view = coords.as_array();
    let (_, t_len, slots, xy) = view.dim();
    if xy != 2 || t_len < 1 || slots < 1 {
        return Err(PyValueError::new_err(format!(
            "coords must have shape (B, T, 1 + n*, 2) with T >= 1, got {:?}",
            view.shape()
        )));
    }
    let out = py
        .detach(|| cluster::qtc_from_coords(view, radius, &p))
        .map_err(PyMemoryError::new_err)?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(build_samples, m)?)?;
    m.add_function(wrap_pyfunction!(coord_windows, m)?)?;
    m.add_function(wrap_pyfunction!(qtc_windows, m)?)?;
    m.add_function(wrap_pyfunction!(qtc_from_coords, m)?)?;
    Ok(())
}
