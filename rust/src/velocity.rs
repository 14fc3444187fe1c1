//! Constant velocity's QTC states: what the velocity skip of a QTC model starts from
//! (`masi_model/model/skips.py`) and the `cv,1` / `cv,2` labels of the same windows.
//!
//! From a sample's history coordinates (the `coord_windows` layout, relative to the ego's last
//! history position) every series present at the last step moves on with its last step's
//! velocity (zero when it was missing the step before); a series missing at the last step is
//! absent over the whole horizon. The positions are rounded to f32 first, as a model's batch
//! holds them, and extrapolated in f64: `last + (t + 1) v`, the order of
//! `masi_model.evaluation.baselines.extrapolate`. The labels come from
//! [`crate::cluster::labels_into`], the true labels' own rule.

use ndarray::{Array3, ArrayView4};
use rayon::prelude::*;

use crate::cluster::labels_into;
use crate::error::{filled, shape_str, shaped, KernelError, KernelResult};
use crate::qtc::QtcParams;

/// Samples handed to one rayon task, at least (a frame's few dozen stay on the calling thread).
const MIN_SAMPLES: usize = 64;

/// QTC states (B, future, n*) of constant velocity from windows (B, >= history, 1 + n*, 2).
///
/// # Errors
/// [`KernelError::Shape`] for a window shorter than `history`, `history` 0 or no ego slot;
/// [`KernelError::Size`] when the output or a sample's label window does not fit in memory.
pub fn velocity_states(
    windows: ArrayView4<f64>,
    history: usize,
    future: usize,
    radius: f64,
    p: &QtcParams,
) -> KernelResult<Array3<u16>> {
    let (b, t_len, slots, xy) = windows.dim();
    if xy != 2 || slots < 1 || history < 1 || t_len < history {
        return Err(KernelError::Shape(format!(
            "windows must have shape (B, T >= history, 1 + n*, 2) with history >= 1, got {} \
             and history {history}",
            shape_str(windows.shape())
        )));
    }
    let members = slots - 1;
    let overflow = |what: &str| KernelError::Size(format!("velocity_states: {what} overflows"));
    let per_out = future
        .checked_mul(members)
        .ok_or_else(|| overflow("the output size"))?;
    let mut data = filled(b.checked_mul(per_out), 0u16, "velocity_states (B, T_f, n*)")?;
    // one sample's label window (1 + T_f, 1 + n*, 2), checked before any is made
    let window = future
        .checked_add(1)
        .and_then(|n| n.checked_mul(slots * 2))
        .ok_or_else(|| overflow("the label window"))?;
    if per_out > 0 {
        let win = windows.as_standard_layout();
        let flat = win.as_slice().unwrap_or(&[]);
        let per_in = t_len * slots * 2;
        data.par_chunks_mut(per_out)
            .zip(flat.par_chunks(per_in))
            .with_min_len(MIN_SAMPLES)
            .try_for_each(|(out, w)| -> KernelResult<()> {
                let mut coords = filled(Some(window), f64::NAN, "velocity_states window")?;
                extrapolate_into(w, history, future, slots, &mut coords);
                labels_into(&coords, slots, None, radius, p, out);
                Ok(())
            })?;
    }
    shaped((b, future, members), data, "velocity_states")
}

/// One sample's label window `out` (1 + future, slots, 2, all NaN on entry): the last history
/// step, then constant velocity; NaN for a series missing at the last step (x NaN) and for a
/// non-finite result.
fn extrapolate_into(w: &[f64], history: usize, future: usize, slots: usize, out: &mut [f64]) {
    let at = |t: usize, s: usize, d: usize| w[(t * slots + s) * 2 + d] as f32 as f64;
    let seen = |t: usize, s: usize| !at(t, s, 0).is_nan();
    let last = history - 1;
    for s in 0..slots {
        if !seen(last, s) {
            continue;
        }
        let moving = history >= 2 && seen(last - 1, s);
        for d in 0..2 {
            let x = at(last, s, d);
            let v = if moving { x - at(last - 1, s, d) } else { 0.0 };
            out[s * 2 + d] = x;
            for t in 0..future {
                let y = x + (t + 1) as f64 * v;
                out[((1 + t) * slots + s) * 2 + d] = if y.is_finite() { y } else { f64::NAN };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qtc::{state_index, Definition, Variant};
    use ndarray::{arr1, Array4};

    fn params() -> QtcParams {
        QtcParams {
            variant: Variant::C1,
            definition: Definition::Paper,
            threshold: 0.0,
            angle_threshold: 0.0,
            distance_threshold: 0.0,
        }
    }

    #[test]
    fn a_member_walking_straight_at_a_standing_ego_keeps_approaching() {
        // ego still at the origin, member at x = 1.0 then 0.9: towards the ego at every step
        let mut w = Array4::<f64>::zeros((1, 2, 2, 2));
        w[[0, 0, 1, 0]] = 1.0;
        w[[0, 1, 1, 0]] = 0.9;
        let states = velocity_states(w.view(), 2, 3, 5.0, &params()).expect("states");
        assert_eq!(states.shape(), &[1, 3, 1]);
        let expected = state_index(arr1(&[0i8, -1, 0, 0]).view()).expect("a state");
        assert!(states.iter().all(|&s| s == expected));
    }

    #[test]
    fn a_member_missing_at_the_last_step_is_impossible_throughout() {
        let mut w = Array4::<f64>::zeros((1, 2, 2, 2));
        w[[0, 0, 1, 0]] = 1.0;
        w[[0, 1, 1, 0]] = f64::NAN;
        let states = velocity_states(w.view(), 2, 4, 5.0, &params()).expect("states");
        assert!(states.iter().all(|&s| s == Variant::C1.real_states()));
    }

    #[test]
    fn a_horizon_too_long_for_memory_is_a_size_error() {
        let w = Array4::<f64>::zeros((1, 2, 3, 2));
        for future in [usize::MAX / 2 + 1, 1 << 40] {
            let err = velocity_states(w.view(), 2, future, 5.0, &params());
            assert!(matches!(err, Err(KernelError::Size(_))), "{future}");
        }
    }

    #[test]
    fn short_windows_are_refused() {
        let w = Array4::<f64>::zeros((1, 2, 2, 2));
        assert!(velocity_states(w.view(), 3, 4, 5.0, &params()).is_err());
        assert!(velocity_states(w.view(), 0, 4, 5.0, &params()).is_err());
    }
}
