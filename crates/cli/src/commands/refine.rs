//! `tagtwin refine`: self-calibration from the scan (RF bundle adjustment,
//! `tagtwin_locate::refine`). Flags to a config, the library call, and the
//! output folder published whole.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use tagtwin_locate::refine::{
    Block, Note, RefineConfig, Refined, Stop, UnobservedKind, parse_blocks,
};
use tagtwin_locate::steps::Region;

/// Flags of `tagtwin refine`.
#[derive(Debug, Parser)]
pub struct Args {
    /// Reader log (reads.csv) with phase.
    #[arg(long)]
    pub reads: PathBuf,
    /// Device trajectory (TUM).
    #[arg(long)]
    pub trajectory: PathBuf,
    /// Device file (device.toml): the rig to refine.
    #[arg(long)]
    pub device: PathBuf,
    /// Search region of the sar start xmin,ymin,zmin,xmax,ymax,zmax (m, world).
    #[arg(long, value_parser = super::parse_region, allow_hyphen_values = true)]
    pub region: Option<[f64; 6]>,
    /// What to solve, comma separated: lever, clock, offsets, trajectory,
    /// tags, or all (default: all the scan makes observable).
    #[arg(long)]
    pub solve: Option<String>,
    /// Spacing of the trajectory correction's knots, s.
    #[arg(long, default_value_t = 0.5)]
    pub knot_spacing_s: f64,
    /// Random-walk prior of the trajectory correction, m per sqrt(s)
    /// (the tracker's drift).
    #[arg(long, default_value_t = 0.004)]
    pub drift_m_per_sqrt_s: f64,
    /// Let tags whose sar start is flagged only for comparable hologram
    /// peaks or low coherence enter the adjustment when their reads are
    /// at least 0.75 of the unflagged tags' median coherence (helps scans
    /// where sar flags most tags, as shelf-markers; hurts the rack).
    #[arg(long)]
    pub enter_flagged: bool,
    /// Start as `localize --method sar` does: the joint channel-offset
    /// table first, then sar on every tag with it (two sar passes; the
    /// default is one pass with an offset per channel per tag).
    #[arg(long)]
    pub start_table: bool,
    /// Count every read as an independent observation (the default weighs
    /// each tag's reads by its number of independent looks, from the
    /// autocorrelation of its start residuals along the walk: multipath
    /// makes a tag's residuals persist over its aperture).
    #[arg(long)]
    pub independent_reads: bool,
    /// Output folder: device.toml, trajectory.tum, tags.csv, refine.json,
    /// correction.png/.svg.
    #[arg(long)]
    pub out: PathBuf,
}

/// Run `tagtwin refine`.
pub fn run(a: Args) -> Result<()> {
    let t0 = Instant::now();
    // Flags first: a typo fails before any reading.
    let solve = a.solve.as_deref().map(parse_blocks).transpose()?;
    if !(a.knot_spacing_s.is_finite() && a.knot_spacing_s > 0.0) {
        anyhow::bail!(
            "--knot-spacing-s must be positive, got {}",
            a.knot_spacing_s
        );
    }
    if !(a.drift_m_per_sqrt_s.is_finite() && a.drift_m_per_sqrt_s > 0.0) {
        anyhow::bail!(
            "--drift-m-per-sqrt-s must be positive, got {}",
            a.drift_m_per_sqrt_s
        );
    }
    super::check_out_dir(&a.out)?;
    super::refuse_out_over_inputs(
        &a.out,
        &[
            ("--reads", Some(&a.reads)),
            ("--trajectory", Some(&a.trajectory)),
            ("--device", Some(&a.device)),
        ],
    )?;
    let trajectory = tagtwin_io::read_tum_file(&a.trajectory)?;
    let device = tagtwin_io::read_device_file(&a.device)?;
    let mut log = tagtwin_io::read_reads_file(&a.reads)?;
    log.canonicalize();
    let cfg = RefineConfig {
        solve,
        knot_spacing_s: a.knot_spacing_s,
        drift_m_per_sqrt_s: a.drift_m_per_sqrt_s,
        region: a.region.map(Region::from_array),
        enter_ambiguous: a.enter_flagged,
        start_table: a.start_table,
        correlated_reads: !a.independent_reads,
        ..RefineConfig::default()
    };
    let t_load = t0.elapsed().as_secs_f64();
    let out = tagtwin_locate::refine::run(&log, &trajectory, &device, &cfg)
        .with_context(|| format!("refine {}", a.reads.display()))?;
    let t_refine = t0.elapsed().as_secs_f64() - t_load;
    publish(&a, &out)?;
    let r = &out.report;
    for l in &r.lever_arms {
        let (b, f) = (l.translation_m.before, l.translation_m.after);
        outln!(
            "port {}: lever arm {} -> {} m (moved {:.1} mm)",
            l.port,
            xyz(&b),
            xyz(&f),
            1e3 * ((f[0] - b[0]).powi(2) + (f[1] - b[1]).powi(2) + (f[2] - b[2]).powi(2)).sqrt()
        );
    }
    outln!(
        "time_offset_s: {:.4} -> {:.4} s (sigma {})",
        r.time_offset_s.before,
        r.time_offset_s.after,
        r.time_offset_s
            .sigma_after
            .map_or("-".into(), |s| format!("{:.4}", s))
    );
    outln!(
        "{} tags, {} phase reads, {} unknowns in the reduced system; median coherence {:.3} -> {:.3}; trajectory correction rms {:.1} mm, max {:.1} mm (median sigma {:.1} mm); {} iterations",
        r.tags.len(),
        r.n_reads,
        r.n_globals,
        r.median_coherence[0],
        r.median_coherence[1],
        1e3 * r.trajectory_correction.rms_m,
        1e3 * r.trajectory_correction.max_m,
        1e3 * r.trajectory_correction.median_sigma_m().unwrap_or(0.0),
        r.iterations
    );
    for (i, round) in r.rounds.iter().enumerate() {
        outln!(
            "  round {}: {} tags, {} iterations ({} steps accepted), stopped: {}; cost {:.1} -> {:.1}",
            i + 1,
            round.tags,
            round.iterations,
            round.accepted,
            stop_text(round.stop),
            round.cost[0],
            round.cost[1]
        );
    }
    for n in &r.notes {
        outln!("  note: {}", note_text(n));
    }
    outln!(
        "read the inputs in {:.2} s, refined in {:.2} s ({} rounds of sar start and adjustment); wrote {}",
        t_load,
        t_refine,
        cfg.rounds,
        a.out.display()
    );
    Ok(())
}

/// `localize --refine`: the device and trajectory refined by
/// [`tagtwin_locate::refine::run`] with the default config, for the
/// localize pipeline to use in place of the files'.
pub fn refined_inputs(
    log: &tagtwin_core::ReadLog,
    trajectory: Option<tagtwin_core::Trajectory>,
    device: tagtwin_core::Device,
) -> Result<(Option<tagtwin_core::Trajectory>, tagtwin_core::Device)> {
    let Some(trajectory) = trajectory else {
        anyhow::bail!(
            "--refine needs --trajectory: refine corrects the rig and the path the reads are placed on"
        );
    };
    let out = tagtwin_locate::refine::run(log, &trajectory, &device, &RefineConfig::default())
        .context("--refine")?;
    let r = &out.report;
    outln!(
        "refine: {} tags adjusted, time_offset_s {:.4} -> {:.4} s, trajectory correction rms {:.1} mm, {} iterations",
        r.tags.len(),
        r.time_offset_s.before,
        r.time_offset_s.after,
        1e3 * r.trajectory_correction.rms_m,
        r.iterations
    );
    for n in &r.notes {
        outln!("  refine note: {}", note_text(n));
    }
    Ok((Some(out.trajectory), out.device))
}

fn xyz(v: &[f64; 3]) -> String {
    format!("({:.4}, {:.4}, {:.4})", v[0], v[1], v[2])
}

/// Why a round's iterations stopped, in words.
pub fn stop_text(s: Stop) -> &'static str {
    match s {
        Stop::RelativeCost => "converged (relative cost change under the tolerance)",
        Stop::NoDecrease => "converged (no step lowers the cost)",
        Stop::MaxIterations => "iteration limit, not converged",
    }
}

/// The text of a note (refine.json carries the typed note too).
pub fn note_text(n: &Note) -> String {
    match n {
        Note::NotSolved { block } => {
            format!("{} not solved (--solve): kept as given", block.name())
        }
        Note::Unobservable(u) => {
            let what = match u.kind {
                UnobservedKind::Clock => "the clock offset".to_string(),
                UnobservedKind::LeverArm => {
                    let mut s = String::new();
                    for (port, v) in &u.lever {
                        if v.iter().any(|c| c.abs() > 0.1) {
                            let _ = write!(s, "port {port} lever arm along {} ", xyz(v));
                        }
                    }
                    s.trim_end().to_string()
                }
            };
            format!(
                "{what} (device frame) is not determined by the scan (data sigma {:.1} mm): held at the device file's value",
                1e3 * u.data_sigma_m
            )
        }
        Note::TagsLeftOut { count } => format!(
            "{count} tag(s) without a coherent sar start left out of the adjustment; localized as --method auto with the refined rig"
        ),
        Note::NotConverged { iterations } => {
            format!("a round stopped after {iterations} iterations before converging")
        }
    }
}

/// Write the output folder all or nothing.
fn publish(a: &Args, out: &Refined) -> Result<()> {
    let r = &out.report;
    let mut device = Vec::new();
    {
        let mut head = String::from("# Refined by tagtwin refine.\n");
        for l in &r.lever_arms {
            if r.solved.contains(&Block::LeverArm) {
                let _ = writeln!(
                    head,
                    "# port {}: translation {} -> {} m",
                    l.port,
                    xyz(&l.translation_m.before),
                    xyz(&l.translation_m.after)
                );
            }
        }
        if r.solved.contains(&Block::Clock) {
            let _ = writeln!(
                head,
                "# time_offset_s {} -> {} s",
                r.time_offset_s.before, r.time_offset_s.after
            );
        }
        if r.solved.contains(&Block::Offsets) {
            let _ = writeln!(
                head,
                "# [[phase_offset]]: {} channel offsets fitted jointly with the rig",
                r.phase_offsets.len()
            );
        }
        for n in &r.notes {
            let _ = writeln!(head, "# note: {}", note_text(n));
        }
        device.extend_from_slice(head.as_bytes());
        tagtwin_io::write_device(&mut device, &out.device)?;
    }
    let mut traj = Vec::new();
    tagtwin_io::write_tum(&mut traj, &out.trajectory)?;
    let mut tags = Vec::new();
    tagtwin_io::write_tags(&mut tags, &out.tags)?;
    let notes: Vec<String> = r.notes.iter().map(note_text).collect();
    let json = serde_json::to_vec_pretty(&serde_json::json!({
        "report": r,
        "note_text": notes,
    }))?;
    let series = vec![tagtwin_report::plot::PositionSeries {
        name: "trajectory correction (m)".into(),
        points: r
            .trajectory_correction
            .time_s
            .iter()
            .zip(&r.trajectory_correction.offset_m)
            .map(|(t, q)| (*t, nalgebra::Vector3::from(*q)))
            .collect(),
        dots: false,
    }];
    tagtwin_io::write_dir(&a.out, &[], |stage| -> Result<()> {
        for (name, bytes) in [
            ("device.toml", &device),
            ("trajectory.tum", &traj),
            ("tags.csv", &tags),
            ("refine.json", &json),
        ] {
            tagtwin_io::write_atomic(&stage.join(name), |w| w.write_all(bytes))?;
        }
        if !series[0].points.is_empty() {
            tagtwin_report::plot::plot_position_stages(
                "refine: trajectory correction along the path",
                &series,
                &stage.join("correction.png"),
            )?;
        }
        Ok(())
    })
}
