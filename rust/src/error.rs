//! The error of every kernel: what kind of input or output went wrong, and a message naming
//! it. The bindings map each kind to one Python exception in one place
//! (`bindings::kernel_error`), so a shape error can never surface as a `MemoryError`.

use std::fmt;

/// Why a kernel refused to run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum KernelError {
    /// Inputs of the wrong or of inconsistent shapes.
    Shape(String),
    /// An input value outside its domain (an index out of range, an invalid QTC state).
    Value(String),
    /// An output whose size overflows or does not fit in memory.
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
/// `bindings::qtc::filled_by`, where numpy raises the `MemoryError`.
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

/// `data` laid out as an array of `shape`; a length that does not match is a shape error.
pub fn shaped<D: ndarray::Dimension, Sh: ndarray::ShapeBuilder<Dim = D>, T>(
    shape: Sh,
    data: Vec<T>,
    what: &str,
) -> KernelResult<ndarray::Array<T, D>> {
    ndarray::Array::from_shape_vec(shape, data)
        .map_err(|e| KernelError::Shape(format!("{what}: {e}")))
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
    fn a_length_that_does_not_match_the_shape_is_a_shape_error() {
        let err = shaped((2, 3), vec![0u8; 5], "out").unwrap_err();
        assert!(
            matches!(err, KernelError::Shape(ref m) if m.starts_with("out: ")),
            "{err:?}"
        );
        assert_eq!(shaped((2, 2), vec![1u8; 4], "out").unwrap().dim(), (2, 2));
    }
}
