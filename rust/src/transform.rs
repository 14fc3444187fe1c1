//! Frame transforms between a robot's local frame and the fixed world frame (issue: scenes).
