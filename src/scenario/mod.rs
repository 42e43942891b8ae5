//! Ready-made test set-ups (calibration tests of the paper).

pub mod collapse;
pub mod fibre_tension;
pub mod shear;
pub mod sliding;
pub mod sweep;
