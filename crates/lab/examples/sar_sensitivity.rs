//! Sensitivity of the phase localizer (`sar`) to what the tracking and the
//! rig deliver: "what your tracking must deliver" (issue 4, item 4).
//!
//! `cargo run --release -p tagtwin-lab --example sar_sensitivity -- [--seed N] [--quick] [--no-multipath]`
//!
//! The scene is the simulator's `shelf-markers` preset (the handheld reader
//! with optical markers case of issue 4): 36 tags on three shelf levels, the
//! handheld swept in front in horizontal passes about 0.75 m away for 50 s,
//! the 4 ETSI channels, phase reported modulo π with 0.1 rad noise and
//! 12-bit quantization, multipath from the shelf boards, back panel, floor
//! and wall (`--no-multipath`: direct path only). Every studied tag is
//! localized with [`PhaseSar`] on the *estimated* trajectory
//! (`trajectory_est`, what a SLAM system or marker tracker would report),
//! with the device description a user would write and the search region a
//! user would give (the shelf and a margin), as
//! `tagtwin localize --method sar --region ...` does. One knob changes per
//! row, the others stay at the baseline printed in the header (the preset's
//! trajectory noise: 1 cm white + 0.3°, 4 mm/√s drift + 0.05°/√s).
//!
//! - **floor** (header): perfect tracking, with and without multipath: what
//!   the estimator itself achieves on this scene.
//! - **(a1) white noise, (a2) drift** of the estimated position, with no
//!   rotation noise (with the antenna 6 cm from the tracked frame, rotation
//!   errors of a fraction of a degree move it by well under a mm). The
//!   reads are the same in every row; only `trajectory_est` changes.
//! - **(b) antenna offset error**: the simulator uses the true antenna
//!   position in the device frame (`T_DA`); the localizer gets one off by
//!   the given distance along the fixed device-frame direction (1, 1, 1)/√3
//!   (forward, left and up at once), as from a badly measured lever arm.
//!   Baseline reads and trajectory.
//! - **(c) number of channels**: the channel-plan knob, N carriers spread
//!   evenly over the FCC band (902.75-927.25 MHz; one: 915.25 MHz), dwell
//!   0.2 s, random hop order; 50 is the full FCC plan.
//! - **(d) known reflectors** (`--reflectors`, [`SarConfig::reflectors`]),
//!   with perfect tracking: none (the point source), the scene's own
//!   planes, the whole set of planes moved by 0.5-5 cm along (1,1,1)/√3 (a
//!   shelf measured or registered wrong), and every reflection coefficient
//!   replaced by one guess (-0.3, -0.5, -0.9; the scene has -0.3 to -0.7).
//!   Skipped with `--no-multipath`.
//!
//! Each row: the setting; tags localized / tags studied; mean, median and
//! 90th-percentile (numpy linear) 3-D error of the localized tags; `shift`,
//! the median distance each tag's estimate moved from the table's first
//! row (the knob's own effect, separated from the estimator's floor); and
//! the wall time per tag of [`localize_all`] (tags in parallel on every
//! core). The footers name the largest setting whose median shift stays
//! within 1 cm, and the rows within issue 4's 10 cm target (mean error,
//! every tag localized).
//!
//! How to read it: find the row of your tracker (its jitter from pose to
//! pose, its drift over a scan, how well you measured the antenna's phase
//! centre) and read the error to expect, or go from the error you need to
//! what your tracking must deliver. Phase SAR is coherent: position noise
//! must stay well under the phase's wavelength, λ/2 for a 2π reader and λ/4
//! (about 9 cm in this band) for a π-ambiguous one like this, or the
//! hologram decoheres and tags land anywhere; jitter below that averages
//! out over the hundreds of reads per tag. Errors that are systematic over
//! the aperture do not average out: drift moves the estimate by about the
//! bias it reaches. A wrong lever arm moves it by less than the error
//! (about half here): the handheld turns towards the shelf during the
//! sweep, and the part of the error along the line of sight changes every
//! range by nearly the same amount, which the per-channel phase offsets
//! absorb. Compare the `shift` column with the floor: a knob matters once
//! its shift approaches the floor.
//!
//! Deterministic for a seed (the simulator keys every draw by seed; the
//! estimator is deterministic). `--quick` studies every third tag (the
//! scene still has all 36, so reads per tag are unchanged) with fewer rows.
use std::time::Instant;

use nalgebra::Vector3;
use tagtwin_core::{AlignOptions, TagId, align_reads};
use tagtwin_locate::sar::{PhaseSar, SarConfig};
use tagtwin_locate::steps::Region;
use tagtwin_locate::{ScanEvidence, localize_all};
use tagtwin_rf::ChannelPlan;
use tagtwin_sim::{Dataset, Scenario, TrajectoryNoise};

/// One table row.
struct Row {
    setting: String,
    localized: usize,
    total: usize,
    mean_m: f64,
    median_m: f64,
    p90_m: f64,
    /// Median move of the estimates from the table's first row, m.
    shift_m: f64,
    ms_per_tag: f64,
    /// Estimate per studied tag (in `Study::tags` order).
    positions: Vec<Option<Vector3<f64>>>,
}

/// numpy's `percentile` (linear) of sorted values; NaN when empty.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q / 100.0 * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// What every row shares: the localizer and the tags studied.
struct Study {
    sar: PhaseSar,
    /// Indices into the scene's tags (and `Dataset::truth`) that are
    /// localized; the others are simulated (they share the air) but skipped.
    tags: Vec<usize>,
}

impl Study {
    /// Localize the studied tags of `ds` on its estimated trajectory, the
    /// antenna offset of the device description moved by `antenna_error`
    /// (device frame). `reference`: estimates to measure the shift from.
    fn row(
        &self,
        ds: &Dataset,
        antenna_error: Vector3<f64>,
        reference: Option<&Row>,
        setting: String,
    ) -> Row {
        let mut device = ds.device.clone();
        for a in &mut device.antennas {
            a.device_from_antenna.translation.vector += antenna_error;
        }
        let mut al = align_reads(
            &ds.reads,
            Some(&ds.trajectory_est),
            &device,
            &AlignOptions::default(),
        );
        let ids: Vec<Option<TagId>> = self
            .tags
            .iter()
            .map(|&i| ds.reads.id_of(&ds.truth[i].epc))
            .collect();
        let mut keep = vec![false; ds.reads.epcs.len()];
        for id in ids.iter().flatten() {
            keep[id.0 as usize] = true;
        }
        al.reads
            .retain(|a| keep[ds.reads.reads[a.read].tag.0 as usize]);
        let t0 = Instant::now();
        let rows = localize_all(
            &ScanEvidence::new(&ds.reads, None, &device, &al),
            &self.sar,
            &|| {},
        );
        let secs = t0.elapsed().as_secs_f64();
        let positions: Vec<Option<Vector3<f64>>> = ids
            .iter()
            .map(|id| id.and_then(|id| rows[id.0 as usize].position))
            .collect();
        let mut errs: Vec<f64> = self
            .tags
            .iter()
            .zip(&positions)
            .filter_map(|(&i, p)| p.map(|p| (p - ds.truth[i].position).norm()))
            .collect();
        errs.sort_by(f64::total_cmp);
        let mut shifts: Vec<f64> = reference
            .map(|r| {
                r.positions
                    .iter()
                    .zip(&positions)
                    .filter_map(|(a, b)| Some((a.as_ref()? - b.as_ref()?).norm()))
                    .collect()
            })
            .unwrap_or_default();
        shifts.sort_by(f64::total_cmp);
        let mean_m = if errs.is_empty() {
            f64::NAN
        } else {
            errs.iter().sum::<f64>() / errs.len() as f64
        };
        Row {
            setting,
            localized: errs.len(),
            total: self.tags.len(),
            mean_m,
            median_m: percentile(&errs, 50.0),
            p90_m: percentile(&errs, 90.0),
            shift_m: percentile(&shifts, 50.0),
            ms_per_tag: secs * 1e3 / self.tags.len().max(1) as f64,
            positions,
        }
    }
}

fn simulate(sc: &Scenario, seed: u64) -> Dataset {
    tagtwin_sim::simulate(sc, seed, &mut |_| {}).expect("the preset simulates")
}

fn cm(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1}", v * 100.0)
    } else {
        "-".into()
    }
}

/// Print a table. Rows of (a) and (b) go in increasing order of harm
/// (`relative`): the footer names the largest setting up to which the
/// median shift from the first row stays within 1 cm. Every footer names
/// the rows with every tag localized and a mean within issue 4's 10 cm.
fn print_table(title: &str, unit: &str, rows: &[Row], relative: bool) {
    println!("\n{title}");
    println!(
        "{:<26} {:>9} {:>8} {:>8} {:>8} {:>9} {:>8}",
        unit, "localized", "mean cm", "med cm", "p90 cm", "shift cm", "ms/tag"
    );
    for r in rows {
        println!(
            "{:<26} {:>9} {:>8} {:>8} {:>8} {:>9} {:>8.1}",
            r.setting,
            format!("{}/{}", r.localized, r.total),
            cm(r.mean_m),
            cm(r.median_m),
            cm(r.p90_m),
            cm(r.shift_m),
            r.ms_per_tag
        );
    }
    let all = |r: &Row| r.localized == r.total;
    if relative {
        // Shifts print to 0.1 cm: 1.0 counts as within 1 cm; the first
        // row has none.
        let within = rows
            .iter()
            .take_while(|r| all(r) && (r.shift_m.is_nan() || r.shift_m <= 0.0105))
            .last();
        if let Some(r) = within {
            println!(
                "-> estimates move by at most 1 cm (median shift) up to: {}",
                r.setting
            );
        }
    }
    let ok: Vec<&str> = rows
        .iter()
        .filter(|r| all(r) && r.mean_m <= 0.10)
        .map(|r| r.setting.as_str())
        .collect();
    if ok.is_empty() {
        println!("-> no row has every tag localized with a mean within 10 cm");
    } else {
        println!(
            "-> every tag localized, mean within 10 cm: {}",
            ok.join(", ")
        );
    }
}

/// The estimated-trajectory noise of one row of (a).
fn position_noise(white_m: f64, drift_m_per_sqrt_s: f64) -> TrajectoryNoise {
    TrajectoryNoise {
        white_position_m: white_m,
        white_rotation_deg: 0.0,
        drift_position_m_per_sqrt_s: drift_m_per_sqrt_s,
        drift_rotation_deg_per_sqrt_s: 0.0,
    }
}

/// `n` carriers evenly over the FCC band (one: its middle; 50: the plan).
fn fcc_spread(n: usize) -> ChannelPlan {
    match n {
        50 => ChannelPlan::Fcc,
        0 | 1 => ChannelPlan::Custom(vec![915.25e6]),
        _ => ChannelPlan::Custom(
            (0..n)
                .map(|i| 902.75e6 + 24.5e6 * i as f64 / (n - 1) as f64)
                .collect(),
        ),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut seed = 1u64;
    let mut quick = false;
    let mut multipath = true;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seed" => {
                seed = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .expect("--seed takes an integer");
            }
            "--quick" => quick = true,
            "--no-multipath" => multipath = false,
            "-h" | "--help" => {
                println!("sar_sensitivity [--seed N] [--quick] [--no-multipath]");
                return;
            }
            other => panic!("unknown argument '{other}' (use --seed N, --quick, --no-multipath)"),
        }
    }
    let started = Instant::now();

    let mut base = tagtwin_sim::preset("shelf-markers", seed).expect("a preset");
    base.config.multipath = multipath;
    let n_tags = base.scene.tags.len();
    let study = Study {
        // The shelf (1.4 x 0.4 x 1.2 m, boards from z = 0.3 m) with a
        // margin: the region a user gives with --region.
        sar: PhaseSar::new(SarConfig {
            region: Some(Region::from_array([-0.8, -0.1, 0.2, 0.8, 0.5, 1.9])),
            ..Default::default()
        }),
        tags: (0..n_tags).step_by(if quick { 3 } else { 1 }).collect(),
    };

    let ds0 = simulate(&base, seed);
    let counts = ds0.reads.reads_per_tag();
    let mut sorted: Vec<usize> = study.tags.iter().map(|&i| counts[i]).collect();
    sorted.sort_unstable();
    let cfg = &base.config;
    let nz = cfg.trajectory_noise;
    println!(
        "sar sensitivity on the simulated `shelf-markers` scene (handheld sweep 0.75 m in front of a shelf), seed {seed}{}{}",
        if quick { ", --quick" } else { "" },
        if multipath { "" } else { ", --no-multipath" }
    );
    println!(
        "scene: {} tags ({} studied), {:.0} s sweep, {} reads ({} to {} per studied tag, median {}), \
         {} {} channels, phase period {:.4} rad, {:.2} rad noise, {} bits, multipath {}",
        n_tags,
        study.tags.len(),
        ds0.stats.duration_s,
        ds0.reads.reads.len(),
        sorted.first().copied().unwrap_or(0),
        sorted.last().copied().unwrap_or(0),
        sorted.get(sorted.len() / 2).copied().unwrap_or(0),
        cfg.channel_plan.frequencies_hz().len(),
        match cfg.channel_plan {
            ChannelPlan::Fcc => "FCC",
            ChannelPlan::Etsi => "ETSI",
            ChannelPlan::Custom(_) => "custom",
        },
        cfg.phase_period_rad,
        cfg.phase_noise_rad,
        cfg.phase_bits,
        if cfg.multipath { "on" } else { "off" },
    );
    println!(
        "baseline trajectory noise (the preset's): white {:.1} cm + {:.2} deg, drift {:.2} cm/sqrt(s) + {:.2} deg/sqrt(s)",
        nz.white_position_m * 100.0,
        nz.white_rotation_deg,
        nz.drift_position_m_per_sqrt_s * 100.0,
        nz.drift_rotation_deg_per_sqrt_s,
    );
    println!(
        "localized on trajectory_est with --region -0.8,-0.1,0.2,0.8,0.5,1.9; errors 3-D over the localized tags; \
         shift: median move of each tag's estimate from the table's first row; ms/tag: wall time, tags in parallel"
    );
    // The estimator's floor on this scene: perfect tracking, and the same
    // without multipath.
    let mut clean = base.clone();
    clean.config.trajectory_noise = position_noise(0.0, 0.0);
    let floor = |what: &str, r: &Row| {
        format!(
            "{what}: mean {} cm, median {} cm, p90 {} cm ({}/{})",
            cm(r.mean_m),
            cm(r.median_m),
            cm(r.p90_m),
            r.localized,
            r.total
        )
    };
    let ds_perfect = simulate(&clean, seed);
    let perfect = study.row(&ds_perfect, Vector3::zeros(), None, String::new());
    let mut line = floor("floor, perfect tracking", &perfect);
    if multipath {
        clean.config.multipath = false;
        let no_mp = study.row(
            &simulate(&clean, seed),
            Vector3::zeros(),
            None,
            String::new(),
        );
        line += &floor("; and with multipath off", &no_mp);
    }
    println!("{line}");

    // (a) Trajectory noise: the reads are the same in every row (the
    // estimated trajectory is drawn from its own stream), only
    // trajectory_est changes.
    let with_noise = |n: TrajectoryNoise| {
        let mut sc = base.clone();
        sc.config.trajectory_noise = n;
        simulate(&sc, seed)
    };
    let whites: &[f64] = if quick {
        &[0.0, 0.01, 0.05]
    } else {
        &[0.0, 0.005, 0.01, 0.02, 0.05]
    };
    let mut rows: Vec<Row> = Vec::new();
    for &w in whites {
        let ds = with_noise(position_noise(w, 0.0));
        let r = study.row(
            &ds,
            Vector3::zeros(),
            rows.first(),
            format!("white {:.1} cm", w * 100.0),
        );
        rows.push(r);
    }
    print_table(
        "(a1) white position noise of the estimated trajectory (per pose at 30 Hz, per axis, 1 sigma; no drift, no rotation noise)",
        "white noise",
        &rows,
        true,
    );
    let drifts: &[f64] = if quick {
        &[0.0, 0.004, 0.02]
    } else {
        &[0.0, 0.001, 0.004, 0.01, 0.02]
    };
    let mut rows: Vec<Row> = Vec::new();
    for &d in drifts {
        let ds = with_noise(position_noise(0.0, d));
        let label = format!(
            "drift {:.1} cm/√s (~{:.0} cm)",
            d * 100.0,
            d * ds.stats.duration_s.sqrt() * 100.0
        );
        let r = study.row(&ds, Vector3::zeros(), rows.first(), label);
        rows.push(r);
    }
    print_table(
        "(a2) random-walk drift of the estimated position (per axis; in brackets the 1-sigma bias reached at the end of the scan; no white noise)",
        "drift",
        &rows,
        true,
    );

    // (b) Antenna offset error, on the baseline dataset.
    let dir = Vector3::new(1.0, 1.0, 1.0).normalize();
    let offsets: &[f64] = if quick {
        &[0.0, 0.01, 0.05]
    } else {
        &[0.0, 0.005, 0.01, 0.02, 0.05]
    };
    let mut rows: Vec<Row> = Vec::new();
    for &e in offsets {
        let r = study.row(
            &ds0,
            dir * e,
            rows.first(),
            format!("offset {:.1} cm", e * 100.0),
        );
        rows.push(r);
    }
    print_table(
        "(b) error of the antenna position in the device frame (T_DA) given to the localizer, along (1,1,1)/sqrt(3); baseline reads and trajectory_est",
        "antenna offset error",
        &rows,
        true,
    );

    // (c) Number of channels.
    let channels: &[usize] = if quick {
        &[1, 4, 16]
    } else {
        &[1, 2, 4, 8, 16, 50]
    };
    let rows: Vec<Row> = channels
        .iter()
        .map(|&n| {
            let mut sc = base.clone();
            sc.config.channel_plan = fcc_spread(n);
            let ds = simulate(&sc, seed);
            study.row(
                &ds,
                Vector3::zeros(),
                None,
                format!("{n} channel{}", if n == 1 { "" } else { "s" }),
            )
        })
        .collect();
    print_table(
        "(c) channels hopped over (evenly spread over 902.75-927.25 MHz, 0.2 s dwell, random order; baseline trajectory noise; shift not applicable)",
        "channels",
        &rows,
        false,
    );

    // (d) Known reflectors (`--reflectors`): how well the shelf's planes
    // must be known. Perfect tracking, so only the planes are wrong.
    if multipath {
        let with_planes = |planes: Vec<tagtwin_rf::Reflector>| Study {
            sar: PhaseSar::new(SarConfig {
                reflectors: planes,
                ..study.sar.config.clone()
            }),
            tags: study.tags.clone(),
        };
        let exact = ds_perfect.scene.reflectors.clone();
        let shifted = |e: f64| {
            let mut p = exact.clone();
            for r in &mut p {
                for (o, d) in r.origin.iter_mut().zip(dir.iter()) {
                    *o += d * e;
                }
            }
            p
        };
        let mut rows: Vec<Row> = vec![study.row(
            &ds_perfect,
            Vector3::zeros(),
            None,
            "none (point source)".into(),
        )];
        let exact_row = with_planes(exact.clone()).row(
            &ds_perfect,
            Vector3::zeros(),
            None,
            "the scene's planes".into(),
        );
        rows.push(exact_row);
        let shifts: &[f64] = if quick {
            &[0.02]
        } else {
            &[0.005, 0.01, 0.02, 0.05]
        };
        for &e in shifts {
            let r = with_planes(shifted(e)).row(
                &ds_perfect,
                Vector3::zeros(),
                rows.get(1),
                format!("planes off {:.1} cm", e * 100.0),
            );
            rows.push(r);
        }
        let guesses: &[f64] = if quick { &[-0.5] } else { &[-0.3, -0.5, -0.9] };
        for &g in guesses {
            let mut p = exact.clone();
            for r in &mut p {
                r.coefficient = g;
            }
            let r = with_planes(p).row(
                &ds_perfect,
                Vector3::zeros(),
                rows.get(1),
                format!("every coefficient {g}"),
            );
            rows.push(r);
        }
        print_table(
            "(d) known reflectors (--reflectors; the scene's boards, back panel, floor and wall, coefficients -0.3 to -0.7): the whole set moved along (1,1,1)/sqrt(3), or every coefficient guessed; perfect tracking; shift from the scene's planes",
            "reflectors given",
            &rows,
            false,
        );
    }
    println!("\ntotal {:.1} s", started.elapsed().as_secs_f64());
}
