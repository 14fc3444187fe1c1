//! Bindings of the frame transforms. The Python wrapper (`masi_fast/transform.py`) converts
//! dtypes and checks the values (finite, unit quaternions); the kernels check the shapes
//! they index.

use numpy::{IntoPyArray, PyArray1, PyArray3, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::transform::{self, Direction};

fn run<'py>(
    py: Python<'py>,
    points: PyReadonlyArray3<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
    direction: Direction,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (pts, poses) = (points.as_array(), poses.as_array());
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
    let out = py.detach(|| transform::yaw_from_quaternion(q))?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(to_world, m)?)?;
    m.add_function(wrap_pyfunction!(to_local, m)?)?;
    m.add_function(wrap_pyfunction!(yaw_from_quaternion, m)?)?;
    Ok(())
}
