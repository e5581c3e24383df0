//! The command-line front ends over the library (the binary only parses arguments).

pub mod calibrate;
pub mod coupling;
pub mod fk;
mod lines;
pub mod node;
pub mod output;
pub mod replay;
pub mod simulate;
