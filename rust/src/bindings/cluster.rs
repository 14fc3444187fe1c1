//! Bindings of the cluster / sample kernels: `build_samples`, `frame_samples`,
//! `qtc_from_coords`, `velocity_states` and the `SampleIndex` class behind the window
//! kernels. The Python wrappers (`masi_fast/samples.py`, `masi_fast/velocity.py`) convert
//! dtypes and check the user-facing arguments (radius, counts, thresholds); the kernels
//! refuse, as [`KernelError`]s, anything that would make them index out of bounds (shapes,
//! flags per column, windows that do not fit, sample rows).

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray1,
    PyReadonlyArray2, PyReadonlyArray3, PyReadonlyArray4, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use super::common::window_params;
use crate::cluster::{self, Membership, SampleSpec};
use crate::error::{unknown_choice, KernelError, KernelResult};
use crate::qtc;

/// "history" or "window".
fn parse_membership(name: &str) -> KernelResult<Membership> {
    match name {
        "history" => Ok(Membership::History),
        "window" => Ok(Membership::Window),
        other => Err(unknown_choice("membership", &["history", "window"], other)),
    }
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
    let is_static = is_static.as_array();
    let membership = parse_membership(membership)?;
    let spec = SampleSpec {
        radius,
        history,
        future,
        stride,
        max_members,
        membership,
    };
    let out = py.detach(|| cluster::build_samples(view, is_static, &spec))?;
    Ok((
        out.ego.into_pyarray(py),
        out.start.into_pyarray(py),
        out.members.into_pyarray(py),
    ))
}

/// (ego, start, members) of the window of `history` steps ending at the last step of `tracks`.
#[pyfunction]
#[pyo3(signature = (tracks, can_be_ego, radius, history, max_members))]
#[allow(clippy::type_complexity)]
fn frame_samples<'py>(
    py: Python<'py>,
    tracks: PyReadonlyArray3<'py, f64>,
    can_be_ego: PyReadonlyArray1<'py, bool>,
    radius: f64,
    history: usize,
    max_members: Option<usize>,
) -> PyResult<(
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<i64>>,
)> {
    let view = tracks.as_array();
    let flags = can_be_ego.as_array();
    let out = py.detach(|| cluster::frame_samples(view, flags, radius, history, max_members))?;
    Ok((
        out.ego.into_pyarray(py),
        out.start.into_pyarray(py),
        out.members.into_pyarray(py),
    ))
}

fn rows_of(rows: &ndarray::ArrayView1<i64>) -> KernelResult<Vec<usize>> {
    rows.iter()
        .map(|&r| {
            usize::try_from(r).map_err(|_| {
                KernelError::Value(format!("rows holds {r}: sample indices must be >= 0"))
            })
        })
        .collect()
}

/// The samples of a scene, checked against it once: the window kernels then only check the
/// rows each call reads, never the whole scene again. The arrays are kept by reference; a
/// call checks its rows against the scene as it is then, so a change made to an array later
/// can give other numbers but never makes a kernel read outside the scene.
#[pyclass(frozen, subclass, module = "masi_fast._masi_fast")]
pub struct SampleIndex {
    tracks: Py<PyArray3<f64>>,
    ego: Py<PyArray1<i64>>,
    start: Py<PyArray1<i64>>,
    members: Py<PyArray2<i64>>,
    history: usize,
    future: usize,
    radius: f64,
}

/// Read-only views of the index's arrays for one call.
struct Borrowed<'py> {
    tracks: PyReadonlyArray3<'py, f64>,
    ego: PyReadonlyArray1<'py, i64>,
    start: PyReadonlyArray1<'py, i64>,
    members: PyReadonlyArray2<'py, i64>,
}

impl Borrowed<'_> {
    fn arrays(&self, history: usize, future: usize) -> PyResult<cluster::SampleArrays<'_>> {
        let (t_len, n, _) = self.tracks.as_array().dim();
        let arrays = cluster::SampleArrays::new(
            self.ego.as_array(),
            self.start.as_array(),
            self.members.as_array(),
            (t_len, n),
            history,
            future,
        )?;
        Ok(arrays)
    }
}

impl SampleIndex {
    fn borrow<'py>(&self, py: Python<'py>) -> PyResult<Borrowed<'py>> {
        Ok(Borrowed {
            tracks: self.tracks.bind(py).try_readonly()?,
            ego: self.ego.bind(py).try_readonly()?,
            start: self.start.bind(py).try_readonly()?,
            members: self.members.bind(py).try_readonly()?,
        })
    }
}

#[pymethods]
impl SampleIndex {
    /// Check `tracks` (T, N, 2), C-contiguous, finite or NaN) and every sample (ego, start,
    /// members: int64 arrays (S,), (S,), (S, n*)) against it.
    #[new]
    #[pyo3(signature = (tracks, ego, start, members, history, future, radius))]
    fn new(
        tracks: Bound<'_, PyArray3<f64>>,
        ego: Bound<'_, PyArray1<i64>>,
        start: Bound<'_, PyArray1<i64>>,
        members: Bound<'_, PyArray2<i64>>,
        history: usize,
        future: usize,
        radius: f64,
    ) -> PyResult<Self> {
        // The kernels read the scene as one flat buffer (the wrapper makes the copy).
        if !tracks.is_c_contiguous() {
            return Err(KernelError::Value("tracks must be C-contiguous".to_string()).into());
        }
        let py = tracks.py();
        let index = SampleIndex {
            tracks: tracks.unbind(),
            ego: ego.unbind(),
            start: start.unbind(),
            members: members.unbind(),
            history,
            future,
            radius,
        };
        let views = index.borrow(py)?;
        qtc::check_tracks(&views.tracks.as_array(), "tracks")?;
        views.arrays(history, future)?.check_all()?;
        drop(views);
        Ok(index)
    }

    /// The scene (T, N, 2).
    #[getter]
    fn tracks(&self, py: Python<'_>) -> Py<PyArray3<f64>> {
        self.tracks.clone_ref(py)
    }

    /// Ego column of each sample (S,).
    #[getter]
    fn ego(&self, py: Python<'_>) -> Py<PyArray1<i64>> {
        self.ego.clone_ref(py)
    }

    /// First step of each window (S,).
    #[getter]
    fn start(&self, py: Python<'_>) -> Py<PyArray1<i64>> {
        self.start.clone_ref(py)
    }

    /// Member columns (S, n*), -1 for a fake member.
    #[getter]
    fn members(&self, py: Python<'_>) -> Py<PyArray2<i64>> {
        self.members.clone_ref(py)
    }

    /// T_h, the history steps of a window.
    #[getter]
    fn history(&self) -> usize {
        self.history
    }

    /// T_f, the future steps of a window.
    #[getter]
    fn future(&self) -> usize {
        self.future
    }

    /// The cluster radius R (m).
    #[getter]
    fn radius(&self) -> f64 {
        self.radius
    }

    /// n*, the member series per sample.
    #[getter]
    fn n_members(&self, py: Python<'_>) -> usize {
        self.members.bind(py).dims()[1]
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.ego.bind(py).len()
    }

    /// Relative coordinates (B, W, 1 + n*, 2) of the listed samples.
    #[pyo3(signature = (rows))]
    fn coord_windows<'py>(
        &self,
        py: Python<'py>,
        rows: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, PyArray4<f64>>> {
        let views = self.borrow(py)?;
        let arrays = views.arrays(self.history, self.future)?;
        let smp = arrays.rows(&rows_of(&rows.as_array())?)?;
        let n_star = views.members.as_array().dim().1;
        let scene = views.tracks.as_array();
        let (h, f) = (self.history, self.future);
        let out = py.detach(|| cluster::coord_windows(scene, &smp, h, f, n_star))?;
        Ok(out.into_pyarray(py))
    }

    /// QTC indices (B, W, n*) of the listed samples.
    #[pyo3(signature = (rows, variant, definition, threshold, angle_threshold))]
    fn qtc_windows<'py>(
        &self,
        py: Python<'py>,
        rows: PyReadonlyArray1<'py, i64>,
        variant: &str,
        definition: &str,
        threshold: f64,
        angle_threshold: f64,
    ) -> PyResult<Bound<'py, PyArray3<u16>>> {
        let p = window_params(variant, definition, threshold, angle_threshold)?;
        let views = self.borrow(py)?;
        let arrays = views.arrays(self.history, self.future)?;
        let smp = arrays.rows(&rows_of(&rows.as_array())?)?;
        let n_star = views.members.as_array().dim().1;
        let scene = views.tracks.as_array();
        let (h, f, r) = (self.history, self.future, self.radius);
        let out = py.detach(|| cluster::qtc_windows(scene, &smp, h, f, n_star, r, &p))?;
        Ok(out.into_pyarray(py))
    }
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
    let p = window_params(variant, definition, threshold, angle_threshold)?;
    let view = coords.as_array();
    let out = py.detach(|| cluster::qtc_from_coords(view, radius, &p))?;
    Ok(out.into_pyarray(py))
}

/// Constant velocity's QTC states (B, future, n*) of coordinate windows (B, T, 1 + n*, 2).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn velocity_states<'py>(
    py: Python<'py>,
    windows: PyReadonlyArray4<'py, f64>,
    history: usize,
    future: usize,
    radius: f64,
    variant: &str,
    definition: &str,
    threshold: f64,
    angle_threshold: f64,
) -> PyResult<Bound<'py, PyArray3<u16>>> {
    let p = window_params(variant, definition, threshold, angle_threshold)?;
    let view = windows.as_array();
    let out = py.detach(|| crate::velocity::velocity_states(view, history, future, radius, &p))?;
    Ok(out.into_pyarray(py))
}

/// F^ts's strangers' tracks from their own windows (`crate::own_tracks`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn strangers_own_tracks<'py>(
    py: Python<'py>,
    coords: PyReadonlyArray4<'py, f64>,
    x: PyReadonlyArray4<'py, f32>,
    x_mask: PyReadonlyArray3<'py, bool>,
    anchor: PyReadonlyArray3<'py, f32>,
    part: PyReadonlyArray1<'py, i64>,
    ego: PyReadonlyArray1<'py, i64>,
    start: PyReadonlyArray1<'py, i64>,
    members: PyReadonlyArray2<'py, i64>,
    near_m: f64,
) -> PyResult<Bound<'py, PyArray4<f64>>> {
    let (c, xv, mv, av) = (
        coords.as_array(),
        x.as_array(),
        x_mask.as_array(),
        anchor.as_array(),
    );
    let ids = crate::own_tracks::WindowIds {
        part: part.as_array(),
        ego: ego.as_array(),
        start: start.as_array(),
        members: members.as_array(),
    };
    let out = py.detach(|| crate::own_tracks::strangers_own_tracks(c, xv, mv, av, &ids, near_m))?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(build_samples, m)?)?;
    m.add_function(wrap_pyfunction!(frame_samples, m)?)?;
    m.add_class::<SampleIndex>()?;
    m.add_function(wrap_pyfunction!(qtc_from_coords, m)?)?;
    m.add_function(wrap_pyfunction!(velocity_states, m)?)?;
    m.add_function(wrap_pyfunction!(strangers_own_tracks, m)?)?;
    Ok(())
}
