//! The `shapes` subcommand (filled in below).
