//! Frame transforms between a robot's local frame and the fixed world frame.
//!
//! A pose is the robot's (x, y, yaw) in the world frame at one step. A point p_local seen by
//! the robot maps to the world as `p_world = R(yaw) p_local + (x, y)` (a nalgebra
//! `Isometry2`), and back with the inverse isometry. Every kernel works on ndarray views and
//! knows nothing of Python; frames are spread over rayon's threads. A NaN point stays NaN, and
//! a frame whose pose holds a NaN maps every point to NaN.

use nalgebra::{Isometry2, Point2, Vector2};
use ndarray::{Array1, Array3, ArrayView2, ArrayView3, Axis, Zip};
use rayon::prelude::*;

use crate::error::{filled, shape_str, shaped, KernelError, KernelResult};

/// Which way a transform goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Robot's local frame to the world frame.
    ToWorld,
    /// World frame to the robot's local frame.
    ToLocal,
}

/// The isometry of a pose (x, y, yaw), or `None` when the pose holds a NaN.
#[inline]
fn isometry(x: f64, y: f64, yaw: f64) -> Option<Isometry2<f64>> {
    if x.is_nan() || y.is_nan() || yaw.is_nan() {
        return None;
    }
    Some(Isometry2::new(Vector2::new(x, y), yaw))
}

/// Transform `points` (T, N, 2) with one pose (T, 3) per frame.
///
/// # Errors
/// [`KernelError::Shape`] unless points is (T, N, 2) and poses (T, 3);
/// [`KernelError::Size`] when the output does not fit in memory (e.g. `points` is a huge
/// zero-stride view).
pub fn transform(
    points: ArrayView3<f64>,
    poses: ArrayView2<f64>,
    direction: Direction,
) -> KernelResult<Array3<f64>> {
    let (t, _) = crate::qtc::check_tracks(&points, "points")?;
    if poses.ncols() != 3 {
        return Err(KernelError::Shape(format!(
            "poses must have shape (T, 3) (x, y, yaw per frame), got {}",
            shape_str(poses.shape())
        )));
    }
    if poses.nrows() != t {
        return Err(KernelError::Shape(format!(
            "poses must have one row per frame of points: expected {t} rows, got {}",
            poses.nrows()
        )));
    }
    let (t, n, d) = points.dim();
    let cells = filled(
        t.checked_mul(n).and_then(|c| c.checked_mul(d)),
        f64::NAN,
        "transform output (T, N, 2)",
    )?;
    let mut out: Array3<f64> = shaped(points.dim(), cells, "transform output")?;
    out.axis_iter_mut(Axis(0))
        .into_par_iter()
        .zip(points.axis_iter(Axis(0)).into_par_iter())
        .zip(poses.axis_iter(Axis(0)).into_par_iter())
        .for_each(|((mut frame_out, frame), pose)| {
            let Some(iso) = isometry(pose[0], pose[1], pose[2]) else {
                return;
            };
            let iso = match direction {
                Direction::ToWorld => iso,
                Direction::ToLocal => iso.inverse(),
            };
            for (mut o, p) in frame_out
                .axis_iter_mut(Axis(0))
                .zip(frame.axis_iter(Axis(0)))
            {
                let (px, py) = (p[0], p[1]);
                if px.is_nan() || py.is_nan() {
                    continue;
                }
                let q = iso.transform_point(&Point2::new(px, py));
                o[0] = q.x;
                o[1] = q.y;
            }
        });
    Ok(out)
}

/// Yaw (rotation about z, radians in (-pi, pi]) of unit quaternions given as rows (x, y, z, w).
///
/// yaw = atan2(2 (w z + x y), 1 - 2 (y^2 + z^2)); a row holding a NaN gives NaN. The formula
/// assumes unit quaternions (the Python wrapper checks the norm).
///
/// # Errors
/// [`KernelError::Shape`] unless `q` is (Q, 4).
pub fn yaw_from_quaternion(q: ArrayView2<f64>) -> KernelResult<Array1<f64>> {
    if q.ncols() != 4 {
        return Err(KernelError::Shape(format!(
            "quaternions must have shape (..., 4) (x, y, z, w), got {}",
            shape_str(q.shape())
        )));
    }
    let mut out = Array1::<f64>::zeros(q.nrows());
    Zip::from(&mut out).and(q.rows()).par_for_each(|o, r| {
        let (x, y, z, w) = (r[0], r[1], r[2], r[3]);
        *o = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn quarter_turn_to_world_and_back() {
        // Robot at (1, 2) facing +y: a point 1 m ahead (local (1, 0)) is at world (1, 3).
        let pts = array![[[1.0, 0.0], [0.0, 1.0]]];
        let poses = array![[1.0, 2.0, FRAC_PI_2]];
        let w = transform(pts.view(), poses.view(), Direction::ToWorld).unwrap();
        assert!((w[[0, 0, 0]] - 1.0).abs() < 1e-12 && (w[[0, 0, 1]] - 3.0).abs() < 1e-12);
        assert!((w[[0, 1, 0]] - 0.0).abs() < 1e-12 && (w[[0, 1, 1]] - 2.0).abs() < 1e-12);
        let back = transform(w.view(), poses.view(), Direction::ToLocal).unwrap();
        for (a, b) in back.iter().zip(pts.iter()) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn nan_points_and_poses_stay_nan() {
        let pts = array![[[f64::NAN, 0.0], [1.0, 1.0]], [[1.0, 1.0], [2.0, 2.0]]];
        let poses = array![[0.0, 0.0, 0.3], [f64::NAN, 0.0, 0.0]];
        let w = transform(pts.view(), poses.view(), Direction::ToWorld).unwrap();
        assert!(w[[0, 0, 0]].is_nan() && w[[0, 0, 1]].is_nan());
        assert!(w[[0, 1, 0]].is_finite());
        assert!(w.index_axis(Axis(0), 1).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn empty_inputs() {
        let pts = Array3::<f64>::zeros((0, 3, 2));
        let poses = ndarray::Array2::<f64>::zeros((0, 3));
        assert_eq!(
            transform(pts.view(), poses.view(), Direction::ToLocal)
                .unwrap()
                .dim(),
            (0, 3, 2)
        );
        let q = ndarray::Array2::<f64>::zeros((0, 4));
        assert_eq!(yaw_from_quaternion(q.view()).unwrap().len(), 0);
    }

    #[test]
    fn yaw_of_rotation_about_z() {
        let a: f64 = 0.7;
        let q = array![
            [0.0, 0.0, (a / 2.0).sin(), (a / 2.0).cos()],
            [0.0, 0.0, 0.0, 1.0]
        ];
        let y = yaw_from_quaternion(q.view()).unwrap();
        assert!((y[0] - a).abs() < 1e-12);
        assert_eq!(y[1], 0.0);
    }
}
