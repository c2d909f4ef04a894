//! Time the RF Vision trials of `tagtwin_sim::pantilt`: the paper's 6
//! scans (18 object trials) and N randomized ones, with what each holds.
//!
//! `cargo run --release -p tagtwin-sim --example pan_tilt_trials -- [N] [--out DIR]`
//! (N random trials, default 200; `--out` writes each paper trial's
//! rgb.png, depth.png and labels of the first random trials for a look).

use std::time::Instant;

use rayon::prelude::*;
use tagtwin_sim::pantilt::{self, Spread};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: u64 = args.iter().find_map(|a| a.parse().ok()).unwrap_or(200);
    let out = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1))
        .map(std::path::PathBuf::from);

    let t0 = Instant::now();
    let paper = pantilt::paper_trials();
    let paper_s = t0.elapsed().as_secs_f64();
    for t in &paper {
        let ds = &t.dataset;
        println!(
            "{:<30} reads {:>6} rounds {:>5} scan {:>5.1} s  objects {}",
            t.name,
            ds.stats.reads,
            ds.stats.rounds,
            ds.stats.duration_s,
            t.objects
                .iter()
                .map(|o| format!("{} {} px", o.name, o.pixels))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some(dir) = &out {
            let d = dir.join(&t.name);
            std::fs::create_dir_all(&d).expect("create the output folder");
            tagtwin_io::write_rgb_png_file(d.join("rgb.png"), t.rgb()).expect("write rgb.png");
            tagtwin_io::write_depth_png_file(d.join("depth.png"), t.depth())
                .expect("write depth.png");
            for o in &t.images().object_images {
                tagtwin_io::write_rgb_png_file(d.join(format!("{}.png", o.name)), &o.image)
                    .expect("write an object image");
            }
        }
    }
    println!("paper trials: {} scans in {paper_s:.2} s", paper.len());

    let t1 = Instant::now();
    let summary: Vec<(usize, usize, u64, Vec<f64>)> = (0..n)
        .into_par_iter()
        .map(|seed| {
            let t = pantilt::random_trial(seed, Spread::InView);
            let seen = t.objects.iter().filter(|o| o.pixels > 50).count();
            let errs = t
                .objects
                .iter()
                .flat_map(|o| {
                    o.bearings
                        .iter()
                        .filter_map(|&(port, az, _)| {
                            Some((peak_pan_deg(&t, &o.epc, port)? - az.to_degrees()).abs())
                        })
                        .collect::<Vec<_>>()
                })
                .collect();
            (t.objects.len(), seen, t.dataset.stats.reads, errs)
        })
        .collect();
    let random_s = t1.elapsed().as_secs_f64();
    let tagged: usize = summary.iter().map(|s| s.0).sum();
    let seen: usize = summary.iter().map(|s| s.1).sum();
    let reads: u64 = summary.iter().map(|s| s.2).sum();
    println!(
        "random trials: {n} in {random_s:.2} s ({:.0} ms each on {} threads); {tagged} tagged objects, {seen} with > 50 px in view; {:.0} reads per trial",
        1e3 * random_s / n.max(1) as f64,
        rayon::current_num_threads(),
        reads as f64 / n.max(1) as f64
    );
    let mut errs: Vec<f64> = summary.iter().flat_map(|s| s.3.iter().copied()).collect();
    errs.sort_by(f64::total_cmp);
    let q = |p: f64| errs[((errs.len() - 1) as f64 * p).round() as usize];
    println!(
        "pan of the strongest RSSI (mean over tilts, 3-pan box)  vs the true azimuth from each antenna: median {:.1} deg, 90 % {:.1} deg, max {:.1} deg ({} tag-antenna pairs)",
        q(0.5),
        q(0.9),
        q(1.0),
        errs.len()
    );
    if let Some(dir) = &out {
        for seed in 0..3 {
            let t = pantilt::random_trial(seed, Spread::InView);
            let d = dir.join(&t.name);
            std::fs::create_dir_all(&d).expect("create the output folder");
            tagtwin_io::write_rgb_png_file(d.join("rgb.png"), t.rgb()).expect("write rgb.png");
        }
    }
}

/// The pan (degrees) at which the mean RSSI of `epc` on `port`, over all
/// tilts and smoothed over three neighbouring pans, is largest.
fn peak_pan_deg(t: &pantilt::Trial, epc: &str, port: u32) -> Option<f64> {
    let id = t.reads().id_of(&epc.parse().ok()?)?;
    let pans = t.scenario.config.pan_tilt.pans_rad();
    let mut sum = vec![0.0; pans.len()];
    let mut cnt = vec![0.0; pans.len()];
    for r in t
        .reads()
        .reads
        .iter()
        .filter(|r| r.tag == id && r.antenna == port)
    {
        let p = r.pan_rad?;
        let k = pans.iter().position(|q| (q - p).abs() < 1e-9)?;
        sum[k] += r.rssi_dbm?;
        cnt[k] += 1.0;
    }
    let mean: Vec<Option<f64>> = (0..pans.len())
        .map(|k| (cnt[k] > 0.0).then(|| sum[k] / cnt[k]))
        .collect();
    let smooth = |k: usize| {
        let v: Vec<f64> = (k.saturating_sub(1)..(k + 2).min(pans.len()))
            .filter_map(|j| mean[j])
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    (0..pans.len())
        .filter_map(|k| smooth(k).map(|v| (k, v)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| pans[k].to_degrees())
}
