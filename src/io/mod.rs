//! Everything that touches files: scenario TOML, CSV, VTK, plots. Units are converted to SI here.

pub mod atomic;
pub mod checkpoint;
pub mod config;
pub mod measurement;
pub mod output;
pub mod plot;
pub mod plot_compare;
pub mod plot_more;
pub mod vtk;
