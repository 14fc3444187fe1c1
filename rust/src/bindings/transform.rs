//! Bindings of the frame transforms. The Python wrapper (`masi_fast/transform.py`) converts
//! dtypes and checks shapes first; these functions still refuse what would make a kernel
//! misbehave.

use numpy::{IntoPyArray, PyArray1, PyArray3, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::transform::{self, Direction};

fn run<'py>(
    py: Python<'py>,
    points: PyReadonlyArray3<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
    direction: Direction,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (pts, poses) = (points.as_array(), poses.as_array());
    let (t, _, d) = pts.dim();
    if d != 2 {
        return Err(PyValueError::new_err(format!(
            "points must have shape (T, N, 2), got last axis {d}"
        )));
    }
    if poses.dim() != (t, 3) {
        return Err(PyValueError::new_err(format!(
            "poses must have shape (T, 3) = ({t}, 3) (x, y, yaw per frame of points), got {:?}",
            poses.shape()
        )));
    }
    if pts.iter().chain(poses.iter()).any(|v| v.is_infinite()) {
        return Err(PyValueError::new_err(
            "points and poses must hold finite values or NaN, found inf",
        ));
    }
    let out = py.detach(|| transform::transform(pts, poses, direction))?;
    Ok(out.into_pyarray(py))
}

/// Robot-local points (T, N, 2) to the world frame with poses (T, 3) = (x, y, yaw).
#[pyfunction]
fn to_world<'py>(
    py: Python<'py>,
    points: PyReadonlyArray3<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    run(py, points, poses, Direction::ToWorld)
}

/// World points (T, N, 2) to the robot's local frame with poses (T, 3) = (x, y, yaw).
#[pyfunction]
fn to_local<'py>(
    py: Python<'py>,
    points: PyReadonlyArray3<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    run(py, points, poses, Direction::ToLocal)
}

/// Yaw (radians) of quaternions given as rows (x, y, z, w), shape (Q, 4).
#[pyfunction]
fn yaw_from_quaternion<'py>(
    py: Python<'py>,
    quaternions: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let q = quaternions.as_array();
    if q.ncols() != 4 {
        return Err(PyValueError::new_err(format!(
            "quaternions must have shape (Q, 4) (x, y, z, w), got {:?}",
            q.shape()
        )));
    }
    let out = py.detach(|| transform::yaw_from_quaternion(q));
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(to_world, m)?)?;
    m.add_function(wrap_pyfunction!(to_local, m)?)?;
    m.add_function(wrap_pyfunction!(yaw_from_quaternion, m)?)?;
    Ok(())
}
