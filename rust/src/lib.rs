//! masi's Rust core. Domain kernels (`qtc`, `bc`, `chain`, `transform`, `cluster`) are plain Rust on ndarray
//! views; `bindings` is the only module that knows about Python.

pub mod bc;
pub mod chain;
pub mod cluster;
pub mod qtc;
pub mod transform;

mod bindings;

/// A vector of `len` copies of `fill`, or an error naming the size when `len` overflows or
/// the memory is not available (so that a huge request raises `MemoryError` in Python instead
/// of aborting the process).
pub(crate) fn filled<T: Clone>(len: Option<usize>, fill: T, what: &str) -> Result<Vec<T>, String> {
    let bytes = len.and_then(|l| l.checked_mul(std::mem::size_of::<T>()));
    let (Some(len), Some(bytes)) = (len, bytes) else {
        return Err(format!("{what}: the output size overflows"));
    };
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| format!("{what}: cannot allocate {bytes} bytes"))?;
    v.resize(len, fill);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filled_reports_overflow_and_huge_requests() {
        assert!(filled(None, 0u8, "x").is_err());
        assert!(filled(Some(usize::MAX / 2), 0u64, "x").is_err());
        assert!(filled(Some(1usize << 60), 0u8, "x").is_err());
        assert_eq!(filled(Some(3), 7u16, "x").unwrap(), vec![7, 7, 7]);
    }
}
