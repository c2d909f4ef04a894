//! `tagtwin demo`: flags to [`tagtwin_lab::demo::run`], its sections
//! printed as they finish.

use std::path::PathBuf;

use anyhow::Result;

use super::localize::Bars;

/// Flags of `demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "tagtwin-demo")]
    pub out: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Particles of the particle filter.
    #[arg(long, default_value_t = 256)]
    pub particles: usize,
    /// Also render shelf-markers' camera frames (10 Hz, about 35 s on 2
    /// cores) and track the handheld from the markers detected in them, for
    /// the "tracked" sar row, instead of from the simulated detections.
    #[arg(long)]
    pub frames: bool,
}

/// Run `demo`.
pub fn run(a: Args) -> Result<()> {
    if a.particles == 0 || a.particles > 1_000_000 {
        anyhow::bail!("--particles must be within 1..1000000");
    }
    super::prepare_out_dir(&a.out)?;
    let cfg = tagtwin_lab::demo::DemoConfig {
        out: a.out,
        seed: a.seed,
        particles: a.particles,
        frames: a.frames,
    };
    tagtwin_lab::demo::run(&cfg, &Bars::default(), &mut |s| super::print_block(s))?;
    Ok(())
}
