//! Ready-made test set-ups (calibration tests of the paper).

pub mod fibre_tension;
