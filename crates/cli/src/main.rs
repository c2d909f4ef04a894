//! `tagtwin`: find where every RFID-tagged item is, and check how well.
//!
//! Flags and glue only: every subcommand reads its inputs with `tagtwin-io`,
//! calls the library crates, and writes its outputs atomically.

/// `println!` to stdout that ends the program quietly when the reader of
/// the pipe has gone (`tagtwin inspect ... | head`), instead of panicking.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` counterpart of [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::write_stdout(format_args!($($arg)*))
    };
}

mod commands;
mod progress;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Subcommand};

/// tagtwin: locate RFID-tagged items from a handheld or robot-mounted reader
/// and build a digital twin of the space.
///
/// Typical flow: `simulate` (or `import` real reader logs) -> `inspect` ->
/// `localize` -> `eval`. `demo` runs all of it on a built-in scene.
#[derive(clap::Parser, Debug)]
#[command(name = "tagtwin", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate a scan with ground truth and write a complete dataset.
    ///
    /// Writes reads.csv, trajectory.tum (the estimated trajectory a tracker
    /// would give), trajectory_true.tum, truth.csv, device.toml,
    /// markers.csv, scene.json (and camera.toml and observations.csv, the
    /// per-frame marker detections, where the scenario has a camera and
    /// markers) into --out. `tagtwin simulate --list` lists the scenarios.
    ///
    /// Example: tagtwin simulate retail-rack --out data/rack --seed 7
    Simulate(commands::simulate::Args),
    /// Convert a real reader export into tagtwin's canonical files.
    ///
    /// Example: tagtwin import adarf ../shared/data/adarf/181219-05-50-8 --out data/adarf-d1
    Import(commands::import::Args),
    /// Show what is in a reader log (and trajectory): reads, tags, rates,
    /// channels, phase period, RSSI, gaps, reads outside the trajectory.
    ///
    /// Example: tagtwin inspect --reads data/rack/reads.csv --trajectory data/rack/trajectory.tum --device data/rack/device.toml
    Inspect(commands::inspect::Args),
    /// Learn the read-probability model of a reader from a calibration
    /// recording (tags at known positions, reader at known poses).
    ///
    /// Example: tagtwin calibrate --reads cal/reads.csv --trajectory cal/trajectory_true.tum --device cal/device.toml --truth cal/truth.csv --out model.json --plot model.png
    Calibrate(commands::calibrate::Args),
    /// Localize every tag in a log and write tags.csv.
    ///
    /// Example: tagtwin localize --reads data/rack/reads.csv --trajectory data/rack/trajectory.tum --device data/rack/device.toml --out data/rack/tags.csv
    Localize(commands::localize::Args),
    /// Self-calibration from the scan (RF bundle adjustment): refine the
    /// antenna lever arms, the clock offset, the channel phase offsets, the
    /// trajectory and the tags jointly from the phase of every tag.
    ///
    /// Example: tagtwin refine --reads data/rack/reads.csv --trajectory data/rack/trajectory.tum --device data/rack/device.toml --out data/rack/refined
    Refine(commands::refine::Args),
    /// Compare localized tags against ground truth: per-tag errors and a
    /// summary (mean, median, p90, max; 3D and horizontal 2D).
    ///
    /// Example: tagtwin eval --truth data/rack/truth.csv --tags data/rack/tags.csv --plot data/rack/err.png
    Eval(commands::eval::Args),
    /// Estimate the device trajectory from per-frame marker detections
    /// (observations.csv): quality filters, windowed k-means, Kalman filter
    /// and RTS smoother; writes a TUM trajectory and per-frame diagnostics.
    ///
    /// Example: tagtwin track --observations data/shelf/observations.csv --camera data/shelf/camera.toml --markers data/shelf/markers.csv --out data/shelf/trajectory_tracked.tum --truth data/shelf/trajectory_true.tum
    Track(commands::track::Args),
    /// Compare an estimated trajectory with a reference as evo does:
    /// timestamp association, optional Umeyama alignment (SE(3) or Sim(3)),
    /// absolute (APE) and relative (RPE) pose error, translation part.
    ///
    /// Example: tagtwin traj-eval --truth ../shared/data/tum-fr1-xyz/freiburg1_xyz-groundtruth.txt --est ../shared/data/tum-fr1-xyz/freiburg1_xyz-rgbdslam.txt --align se3 --rpe-delta 1m --plot traj.png
    TrajEval(commands::traj_eval::Args),
    /// RSSI images of the tags of a pan/tilt scan (Deyle et al.): RSSI over
    /// (azimuth, elevation), smoothed (7 degrees) and scaled to [0, 1], as a
    /// PNG heatmap and a CSV of the numbers; every tag at once without --epc.
    ///
    /// Example: tagtwin rssi-image --reads scan/reads.csv --device scan/device.toml --epc 303400060000000000000000 --out img.png
    RssiImage(commands::rssi_image::Args),
    /// The bearing to every tag of a pan/tilt scan: eq. 6 fitted to RSSI
    /// against pan per antenna (Levenberg-Marquardt), antennas combined,
    /// with its uncertainty and whether it is trustworthy; bearings.csv.
    ///
    /// Example: tagtwin bearing --reads scan/reads.csv --device scan/device.toml --out scan/bearings.csv
    Bearing(commands::bearing::Args),
    /// Pick the requested tagged object in 3D: its RSSI image registered to
    /// the camera, fused with colour histograms (object vs background) and
    /// the depth mask (Deyle et al., eqs. 1-5); writes the Fig. 6 montage.
    /// `fuse train` learns the RSSI feature model from labelled scans;
    /// `fuse eval` runs the paper's evaluation in simulation.
    ///
    /// Example: tagtwin fuse --scan s/reads.csv --device s/device.toml --rgb s/rgb.png --depth s/depth.png --camera s/camera.toml --objects s/objects --epc 303400060000000000000000 --out s/fused
    Fuse(commands::fuse::Args),
    /// The tagged objects found in a scan, from a tag-indexed object
    /// database (objects.csv + images): EPC, name, picture, reads, bearing;
    /// JSON, and a small HTML page with their pictures.
    ///
    /// Example: tagtwin objects --scan scan/reads.csv --objects scan/objects --device scan/device.toml --out scan/menu
    Objects(commands::objects::Args),
    /// Build the digital twin: the map (PLY) with every localized tag in it,
    /// as twin.glb (glTF 2.0), a self-contained offline index.html viewer,
    /// and inventory.csv / inventory.json (each tag filed under its zone).
    ///
    /// Example: tagtwin twin --dataset data/rack --out data/rack/twin   (or --cloud map.ply --tags tags.csv [--trajectory T] [--truth TRUTH] [--zones zones.csv])
    Twin(commands::twin::Args),
    /// Run the whole pipeline on the built-in retail-rack scene: simulate,
    /// localize with every method, evaluate, and print accuracy and time
    /// per tag per method; then the phase localizer (sar) on retail-rack and
    /// shelf-markers against issue 4's targets. No input files needed.
    ///
    /// Example: tagtwin demo --out tagtwin-demo
    Demo(commands::demo::Args),
    /// Every method on every scenario over several seeds, scored against
    /// the truth: mean ± sd over the seeds of the mean, p90 and max 3D
    /// error, the share of tags inside their own 95 % ellipsoid, the
    /// overconfident share and the time per tag; rows that read the
    /// simulator's truth say `(oracle)`. Writes bench.json, bench.txt and
    /// an error CDF.
    ///
    /// Example: tagtwin bench --scenario retail-rack,shelf-markers --method centroid,pf,sar,auto,sar@true-poses --seeds 5 --out bench
    Bench(commands::bench::Args),
}

/// The command line: every subcommand takes negative numbers as values
/// (`--grid-cell-m -0.2` reaches the flag's range check instead of reading
/// as an unknown flag `-0`).
fn parse_cli() -> Cli {
    fn negatives(c: clap::Command) -> clap::Command {
        c.allow_negative_numbers(true).mut_subcommands(negatives)
    }
    let matches = negatives(Cli::command()).get_matches();
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

/// On SIGINT (Ctrl-C): remove the temporary files and staging folders in
/// flight, after any folder swap under way, and exit 130.
fn on_interrupt() {
    let r = ctrlc::set_handler(|| {
        let _held = tagtwin_io::interrupt();
        eprintln!("interrupted: no output written");
        std::process::exit(130);
    });
    if let Err(e) = r {
        eprintln!("note: cannot handle Ctrl-C ({e}); an interrupted run may leave temporary files");
    }
}

fn main() -> ExitCode {
    let cli = parse_cli();
    on_interrupt();
    let result = match cli.command {
        Command::Simulate(a) => commands::simulate::run(a),
        Command::Import(a) => commands::import::run(a),
        Command::Inspect(a) => commands::inspect::run(a),
        Command::Calibrate(a) => commands::calibrate::run(a),
        Command::Localize(a) => commands::localize::run(a),
        Command::Refine(a) => commands::refine::run(a),
        Command::Eval(a) => commands::eval::run(a),
        Command::Track(a) => commands::track::run(a),
        Command::TrajEval(a) => commands::traj_eval::run(a),
        Command::Twin(a) => commands::twin::run(a),
        Command::RssiImage(a) => commands::rssi_image::run(a),
        Command::Bearing(a) => commands::bearing::run(a),
        Command::Objects(a) => commands::objects::run(a),
        Command::Fuse(a) => commands::fuse::run(a),
        Command::Demo(a) => commands::demo::run(a),
        Command::Bench(a) => commands::bench::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Set when an output goes to standard output (`--out -`): the messages
/// [`outln!`] prints then go to stderr, so stdout holds the file only.
pub static STDOUT_IS_OUTPUT: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// Write to stdout (stderr when stdout is an output); exit with success
/// when the pipe is closed.
pub fn write_stdout(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    if STDOUT_IS_OUTPUT.load(std::sync::atomic::Ordering::Relaxed) {
        eprint!("{args}");
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: writing to stdout: {e}");
        std::process::exit(1);
    }
}
