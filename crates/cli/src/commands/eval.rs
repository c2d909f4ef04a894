//! `tagtwin eval`.

use std::path::PathBuf;

use anyhow::Result;

/// Flags of `eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Ground truth (truth.csv: epc,x,y,z).
    #[arg(long)]
    pub truth: PathBuf,
    /// Localized tags (tags.csv).
    #[arg(long)]
    pub tags: PathBuf,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Write an error CDF plot (PNG, plus an SVG beside it).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Run `eval`.
pub fn run(a: Args) -> Result<()> {
    if let Some(p) = &a.plot {
        super::prepare_out_file(p)?;
    }
    let truth = tagtwin_io::read_truth_file(&a.truth)?;
    let tags = tagtwin_io::read_tags_file(&a.tags)?;
    let ev = tagtwin_report::evaluate(&truth, &tags);
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&ev)?);
    } else {
        super::print_block(&ev.table());
    }
    if let Some(p) = &a.plot {
        for f in tagtwin_report::plot_error_cdf(&ev, p)? {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}
