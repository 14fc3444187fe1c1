"""Pure-Python/numpy reference implementations, written straight from the definitions.

Readable rather than fast: the oracle that the Rust kernels are tested against.
"""
