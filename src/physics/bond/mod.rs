//! Bonds inside a rubber fibre.

pub mod parallel_bond;
