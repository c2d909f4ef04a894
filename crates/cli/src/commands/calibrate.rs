//! `tagtwin calibrate` (being written).

use anyhow::{Result, bail};

/// Flags of `calibrate`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Run `calibrate`.
pub fn run(_a: Args) -> Result<()> {
    bail!("calibrate is not implemented yet")
}
