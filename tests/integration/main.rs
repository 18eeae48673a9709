//! Integration tests of the whole program: one test binary (linking is expensive), one module
//! per area.

mod cli;
mod fixtures;
mod flight;
mod localize;
mod operators;
mod runs;
mod support;
