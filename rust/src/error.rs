//! The error of every kernel: what kind of input or output went wrong, and a message naming
//! it. Every failure of the kernels and of the bindings' own argument checks is one of these;
//! the bindings map each kind to one Python exception in one place (`impl From<KernelError>
//! for PyErr` in `bindings/mod.rs`): a shape error is `masi_fast.ShapeError` (a
//! `ValueError`), a value error `ValueError`, a size error `MemoryError`, so a shape error can
//! never surface as a `MemoryError`.

use std::fmt;

/// Why a kernel refused to run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum KernelError {
    /// Inputs of the wrong or of inconsistent shapes (Python: `masi_fast.ShapeError`).
    Shape(String),
    /// An input value outside its domain (an index out of range, an invalid QTC state, an
    /// unknown option name) (Python: `ValueError`).
    Value(String),
    /// An output whose size overflows or does not fit in memory (Python: `MemoryError`).
    Size(String),
}

/// The result of a kernel.
pub type KernelResult<T> = Result<T, KernelError>;

impl fmt::Display for KernelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (KernelError::Shape(msg) | KernelError::Value(msg) | KernelError::Size(msg)) = self;
        f.write_str(msg)
    }
}

impl std::error::Error for KernelError {}

/// A vector of `len` copies of `fill`, or a [`KernelError::Size`] naming the output when `len`
/// overflows or the memory is not available (a huge request then raises `MemoryError` in
/// Python instead of aborting the process). This is for outputs a kernel allocates itself;
/// an output the bindings allocate in numpy for a kernel to fill in place goes through
/// `bindings::common::filled_by`, where numpy raises the `MemoryError`.
pub fn filled<T: Clone>(len: Option<usize>, fill: T, what: &str) -> KernelResult<Vec<T>> {
    let bytes = len.and_then(|l| l.checked_mul(std::mem::size_of::<T>()));
    let (Some(len), Some(bytes)) = (len, bytes) else {
        return Err(KernelError::Size(format!(
            "{what}: the output size overflows"
        )));
    };
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| KernelError::Size(format!("{what}: cannot allocate {bytes} bytes")))?;
    v.resize(len, fill);
    Ok(v)
}

/// A shape as Python prints it: `(2, 3)`, `(5,)`, `()`, so that the kernels' messages read
/// like the wrappers'.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            format!("({})", dims.join(", "))
        }
    }
}

/// The error of an unknown option name, worded as the wrappers' `_validate.choice`:
/// "variant must be one of 'b', 'c1'; got 'x'".
pub fn unknown_choice(what: &str, options: &[&str], got: &str) -> KernelError {
    let quoted: Vec<String> = options.iter().map(|o| py_repr(o)).collect();
    KernelError::Value(format!(
        "{what} must be one of {}; got {}",
        quoted.join(", "),
        py_repr(got)
    ))
}

/// Python's `repr` of a plain string: single quotes unless it holds one and no double quote
/// (backslashes doubled; other escapes are not reproduced).
fn py_repr(s: &str) -> String {
    let s = s.replace('\\', "\\\\");
    if s.contains('\'') && !s.contains('"') {
        format!("\"{s}\"")
    } else {
        format!("'{}'", s.replace('\'', "\\'"))
    }
}

/// `data` laid out as an array of `shape`; a length that does not match is a shape error.
pub fn shaped<D: ndarray::Dimension, Sh: ndarray::ShapeBuilder<Dim = D>, T>(
    shape: Sh,
    data: Vec<T>,
    what: &str,
) -> KernelResult<ndarray::Array<T, D>> {
    let arr = ndarray::Array::from_shape_vec(shape, data).map_err(|e| match e.kind() {
        ndarray::ErrorKind::Overflow => KernelError::Size(format!("{what}: too large an array")),
        _ => KernelError::Shape(format!("{what}: {e}")),
    })?;
    numpy_can_hold(arr.shape(), std::mem::size_of::<T>(), what)?;
    Ok(arr)
}

/// A [`KernelError::Size`] naming `what` unless numpy can make an array of `shape` with items
/// of `item` bytes: numpy refuses one whose extents (a zero one counted once) times the item
/// size pass isize, and rust-numpy hands its NULL on, so an empty output of such a shape
/// would crash the binding that returns it.
pub fn numpy_can_hold(shape: &[usize], item: usize, what: &str) -> KernelResult<()> {
    let cells = shape
        .iter()
        .try_fold(1usize, |a, &x| a.checked_mul(x.max(1)));
    let bytes = cells.and_then(|c| c.checked_mul(item.max(1)));
    if bytes.is_none_or(|b| b > isize::MAX as usize) {
        return Err(KernelError::Size(format!(
            "{what}: an array of shape {} is too large",
            shape_str(shape)
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filled_reports_overflow_and_huge_requests_as_size_errors() {
        for err in [
            filled(None, 0u8, "x").unwrap_err(),
            filled(Some(usize::MAX / 2), 0u64, "x").unwrap_err(),
            filled(Some(1usize << 60), 0u8, "x").unwrap_err(),
        ] {
            assert!(matches!(err, KernelError::Size(_)), "{err:?}");
        }
        assert_eq!(filled(Some(3), 7u16, "x").unwrap(), vec![7, 7, 7]);
    }

    #[test]
    fn shapes_and_choices_read_like_python() {
        assert_eq!(shape_str(&[2, 3]), "(2, 3)");
        assert_eq!(shape_str(&[5]), "(5,)");
        assert_eq!(shape_str(&[]), "()");
        let err = unknown_choice("variant", &["b", "c1"], "x");
        assert_eq!(err.to_string(), "variant must be one of 'b', 'c1'; got 'x'");
        assert_eq!(py_repr("it's"), "\"it's\"");
    }

    #[test]
    fn a_length_that_does_not_match_the_shape_is_a_shape_error() {
        let err = shaped((2, 3), vec![0u8; 5], "out").unwrap_err();
        assert!(
            matches!(err, KernelError::Shape(ref m) if m.starts_with("out: ")),
            "{err:?}"
        );
        assert_eq!(shaped((2, 2), vec![1u8; 4], "out").unwrap().dim(), (2, 2));
    }
}
