//! Force laws. One physical effect per file; each is switched on by one line of the scenario.
