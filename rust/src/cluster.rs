//! Radial clusters and training samples (issue: clusters).
