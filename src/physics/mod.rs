//! Force laws. One physical effect per file; each is switched on by one line of the scenario.
//!
//! Contact laws are split into slots (normal, tangential), each an enum with one variant per model
//! and one file per variant, dispatched statically in the hot loop. Parameters of a contact are
//! fixed when it forms ([`contact::PairLaw::birth`]); forces are updated every step
//! ([`contact::update_for`]).

pub mod bond;
pub mod contact;
pub mod effects;
pub mod forcing;
