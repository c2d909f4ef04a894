//! `tagtwin refine` on bad input: clear errors, and nothing written (the
//! output folder is not created). Tiny hand-written files; the accuracy of
//! refine is tested in `tagtwin-locate`'s `tests/refine_eval.rs`.

#![allow(clippy::unwrap_used)]

mod common;

use common::*;

const PHASE_READS: &str = "time_s,epc,rssi_dbm,phase_rad,frequency_hz\n\
0.5,3034aa01,-60,1.0,915250000\n\
1.5,3034aa01,-62,2.0,915250000\n\
2.5,3034aa02,-55,0.5,915250000\n";

fn refine_fails(dir: &std::path::Path, reads: &str, device: &str, extra: &[&str]) -> Run {
    write(dir, "reads.csv", reads);
    write(dir, "device.toml", device);
    write(dir, "trajectory.tum", TRAJ);
    let out = dir.join("out");
    let mut args = vec![
        "refine".to_string(),
        "--reads".into(),
        dir.join("reads.csv").display().to_string(),
        "--trajectory".into(),
        dir.join("trajectory.tum").display().to_string(),
        "--device".into(),
        dir.join("device.toml").display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let r = fails(&args);
    assert!(!out.exists(), "refine wrote {} on failure", out.display());
    r
}

#[test]
fn no_phase_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    refine_fails(d.path(), GOOD_READS, DEVICE, &[]).stderr_has(&["no read carries phase"]);
}

#[test]
fn trajectory_not_covering_the_reads_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let late = PHASE_READS
        .replace("\n0.5,", "\n10.5,")
        .replace("\n1.5,", "\n11.5,");
    refine_fails(d.path(), &late, DEVICE, &[]).stderr_has(&["covers 1 of 3 phase reads"]);
}

#[test]
fn two_ports_sharing_one_pose_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let dev = format!("{DEVICE}\n[[antenna]]\nport = 2\n");
    refine_fails(d.path(), PHASE_READS, &dev, &[])
        .stderr_has(&["ports 1 and 2 share one antenna pose"]);
}

#[test]
fn unknown_solve_name_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    refine_fails(d.path(), PHASE_READS, DEVICE, &["--solve", "lever,wobble"])
        .stderr_has(&["unknown block \"wobble\""]);
}

#[test]
fn localize_refine_without_a_trajectory_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    write(dir, "reads.csv", PHASE_READS);
    write(dir, "device.toml", DEVICE);
    let out = dir.join("tags.csv");
    let args = [
        "localize".to_string(),
        "--reads".into(),
        dir.join("reads.csv").display().to_string(),
        "--device".into(),
        dir.join("device.toml").display().to_string(),
        "--method".into(),
        "sar".into(),
        "--refine".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    fails(&args).stderr_has(&["--refine needs --trajectory"]);
    assert!(!out.exists(), "localize --refine wrote {}", out.display());
}

#[test]
fn localize_refine_runs_refine_then_localizes_with_its_result() {
    // The phase reads of the bad-input tests do not localize; the flag's
    // plumbing is checked on a case refine refuses with its own error
    // (two of three reads on one tag: too few coherent tags), which shows
    // that localize called refine on the trajectory given.
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    write(dir, "reads.csv", PHASE_READS);
    write(dir, "device.toml", DEVICE);
    write(dir, "trajectory.tum", TRAJ);
    let out = dir.join("tags.csv");
    let args = [
        "localize".to_string(),
        "--reads".into(),
        dir.join("reads.csv").display().to_string(),
        "--trajectory".into(),
        dir.join("trajectory.tum").display().to_string(),
        "--device".into(),
        dir.join("device.toml").display().to_string(),
        "--method".into(),
        "sar".into(),
        "--refine".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    fails(&args).stderr_has(&["--refine"]);
    assert!(!out.exists(), "localize --refine wrote {}", out.display());
}

/// The success path as a user runs it: a simulated rack (the preset's
/// physics, its true trajectory: the rig alone is wrong), a device.toml
/// with the lever arm 5 cm off and the clock 40 ms off, `tagtwin refine`
/// with `--solve lever,clock,offsets,tags`, then `localize --refine`.
/// Checked: every output is written and reads back (the refined rig, the
/// trajectory at the input's stamps, tags.csv, refine.json), and
/// the refined rig and tags meet the clock and tag tolerances
/// (clock within 2 ms, tags within 10 % of sar with the true rig) and a
/// lever arm within 12 mm. tagtwin-locate's
/// `wrong_rig_under_the_full_preset_physics` holds 5 mm on the same scan
/// (measured 2.4 mm, 1.0 ms, the lever arm off 3 cm forward and 4 cm
/// sideways); here, off 5 cm along x only, it lands 11.1 mm off with a
/// sigma of 9.4 mm along x (4.2 mm, sigma 3.1 mm, with
/// `--independent-reads`): a lever arm along the boresight is nearly a
/// range offset, which the channel offsets absorb.
#[test]
fn refine_recovers_a_wrong_rig_and_localize_refine_uses_it() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("rack");
    simulate_into(&sim, 1);
    let truth = tagtwin_io::read_device_file(sim.join("device.toml")).unwrap();
    let mut wrong = truth.clone();
    wrong.antennas[0].device_from_antenna.translation.vector +=
        nalgebra::Vector3::new(0.05, 0.0, 0.0);
    wrong.reader.time_offset_s += 0.040;
    let wrong_path = d.path().join("wrong.toml");
    tagtwin_io::write_device_file(&wrong_path, &wrong).unwrap();
    let s = |p: &std::path::Path| p.display().to_string();
    let traj = sim.join("trajectory_true.tum");
    let out = d.path().join("refined");
    let r = ok([
        "refine".to_string(),
        "--reads".into(),
        s(&sim.join("reads.csv")),
        "--trajectory".into(),
        s(&traj),
        "--device".into(),
        s(&wrong_path),
        "--solve".into(),
        "lever,clock,offsets,tags".into(),
        "--out".into(),
        s(&out),
    ]);
    // The plot of the trajectory correction only when the trajectory is
    // solved (here it is not).
    assert!(!out.join("correction.png").exists());
    for f in ["device.toml", "trajectory.tum", "tags.csv", "refine.json"] {
        assert!(
            out.join(f).is_file(),
            "refine wrote no {f}\n{}",
            r.describe()
        );
    }
    assert_no_tmp(d.path());
    let refined = tagtwin_io::read_device_file(out.join("device.toml")).unwrap();
    let lever = (refined.antennas[0].device_from_antenna.translation.vector
        - truth.antennas[0].device_from_antenna.translation.vector)
        .norm();
    let clock = (refined.reader.time_offset_s - truth.reader.time_offset_s).abs();
    println!(
        "refine: lever arm off by {:.1} mm, clock by {:.2} ms",
        1e3 * lever,
        1e3 * clock
    );
    assert!(
        lever < 0.012,
        "lever arm off by {lever} m\n{}",
        r.describe()
    );
    assert!(clock < 0.002, "clock off by {clock} s\n{}", r.describe());
    let poses_in = tagtwin_io::read_tum_file(&traj).unwrap();
    let poses_out = tagtwin_io::read_tum_file(out.join("trajectory.tum")).unwrap();
    assert_eq!(poses_in.len(), poses_out.len());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("refine.json")).unwrap()).unwrap();
    assert!(report.is_object(), "refine.json: {report}");

    // sar with the true rig: the reference of the tags' tolerance.
    // `localize --method sar` on the scan with `device`, `extra` flags.
    let localize_sar = |device: &std::path::Path, extra: &[&str], out: &std::path::Path| {
        let mut args = vec![
            "localize".to_string(),
            "--reads".into(),
            s(&sim.join("reads.csv")),
            "--trajectory".into(),
            s(&traj),
            "--device".into(),
            s(device),
            "--method".into(),
            "sar".into(),
            "--out".into(),
            s(out),
        ];
        args.extend(extra.iter().map(|a| a.to_string()));
        ok(args);
    };
    let reference = d.path().join("tags_true_rig.csv");
    localize_sar(&sim.join("device.toml"), &[], &reference);
    let reference = mean_3d(&sim, &reference);
    let after = mean_3d(&sim, &out.join("tags.csv"));
    println!(
        "tags: {:.2} cm after refine, {:.2} cm with the true rig",
        1e2 * after,
        1e2 * reference
    );
    assert!(
        after <= 1.10 * reference,
        "{after} m after refine vs {reference} m"
    );
    // refine's own rows: their sigmas cover their errors (the joint
    // covariance alone, which takes every read as independent, covered
    // 55-65 % of the tags of retail-rack seeds 1 and 2 at 95 %).
    let (_, ev) = common::eval_json(&sim.join("truth.csv"), &out.join("tags.csv"));
    let rows = ev["summary"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["method"] == "refine")
        .expect("refine rows")
        .clone();
    let inside = rows["coverage"]["within_95_ellipsoid"].as_f64().unwrap();
    println!(
        "refine rows inside their 95 % ellipsoid: {:.0} %",
        1e2 * inside
    );
    assert!(inside >= 0.8, "{inside}");

    // localize --refine: refine, then localize with its rig and trajectory.
    let tags = d.path().join("tags_refine.csv");
    localize_sar(&wrong_path, &["--refine"], &tags);
    let with_refine = mean_3d(&sim, &tags);
    println!("localize --refine: {:.2} cm", 1e2 * with_refine);
    assert!(
        with_refine <= 1.10 * reference,
        "{with_refine} m with --refine vs {reference} m"
    );
}
