//! The twin as a person uses it: `tagtwin twin` on a simulated shelf
//! (shelf-markers simulates in a fraction of a second where the rack takes
//! 10-15 s; .ci/run checks the demo's rack twin the same way), then
//! index.html opened from disk in headless Chromium (driven by
//! tools/browser/check_twin.mjs with playwright-core): the scene loads with
//! no network, as many tag markers are rendered as the twin says it shows
//! (tags.csv's localized rows less those it skipped, each named), a real
//! click on one shows its EPC in the panel, twin.glb passes the Khronos
//! glTF validator, and the screenshot is not blank.
//!
//! Needs node, Chromium (/usr/bin/chromium or $TAGTWIN_CHROMIUM) and
//! `npm ci` in tools/browser. Without them the test says so and passes,
//! unless TAGTWIN_BROWSER_TEST=require (as .ci/run sets), when it fails.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use serde_json::Value;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// What is missing to run a browser, if anything.
fn missing() -> Option<String> {
    let chromium = std::env::var("TAGTWIN_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    if !Path::new(&chromium).is_file() {
        return Some(format!(
            "no Chromium at {chromium} (apt-get install chromium)"
        ));
    }
    if Command::new("node").arg("--version").output().is_err() {
        return Some("no node on PATH".into());
    }
    let pw = repo().join("tools/browser/node_modules/playwright-core");
    if !pw.is_dir() {
        return Some(format!(
            "{} is missing (run `npm ci` in tools/browser)",
            pw.display()
        ));
    }
    None
}

/// Not blank: many colours, and a good share of pixels away from the
/// most common colour (the background).
fn check_not_blank(png_path: &Path) -> (usize, f64) {
    let decoder = png::Decoder::new(std::fs::File::open(png_path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let px: Vec<[u8; 3]> = buf[..info.buffer_size()]
        .chunks(ch)
        .map(|c| [c[0], c[1 % ch], c[2 % ch]])
        .collect();
    let mut counts = std::collections::HashMap::new();
    for p in &px {
        *counts.entry(*p).or_insert(0usize) += 1;
    }
    let top = counts.values().copied().max().unwrap_or(0);
    (counts.len(), 1.0 - top as f64 / px.len() as f64)
}

#[test]
fn twin_page_renders_tags_and_answers_a_click_in_chromium() {
    if let Some(why) = missing() {
        if std::env::var("TAGTWIN_BROWSER_TEST").as_deref() == Ok("require") {
            panic!("TAGTWIN_BROWSER_TEST=require but {why}");
        }
        println!("skipping the browser test: {why}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("shelf");
    ok(["simulate", "shelf-markers", "--out", s(&d), "--seed", "3"]);
    ok([
        "localize",
        "--reads",
        s(&d.join("reads.csv")),
        "--trajectory",
        s(&d.join("trajectory.tum")),
        "--device",
        s(&d.join("device.toml")),
        "--out",
        s(&d.join("tags.csv")),
    ]);
    let out = d.join("twin");
    let twin = ok(["twin", "--dataset", s(&d), "--out", s(&out)]);
    let tags = tagtwin_io::read_tags_file(d.join("tags.csv")).unwrap();
    let localized = tags.iter().filter(|t| t.position.is_some()).count();
    // "twin: ..., N tags shown, M skipped items, ...": a tag placed far
    // outside the map is skipped (and named), not drawn.
    let shown: usize = twin
        .stdout
        .lines()
        .find_map(|l| {
            let (_, rest) = l.split_once(", ")?;
            rest.split_once(" tags shown")?
                .0
                .rsplit(' ')
                .next()?
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("twin printed no tag count\n{}", twin.describe()));
    let skipped_tags = twin.stdout.matches("  skipped tag ").count();
    assert!(
        shown > 0 && shown <= localized,
        "{shown} shown of {localized}"
    );
    assert_eq!(shown + skipped_tags, localized, "{}", twin.describe());

    let shots = Path::new(env!("CARGO_TARGET_TMPDIR")).join("browser");
    std::fs::create_dir_all(&shots).unwrap();
    let shot = shots.join("twin-shelf-markers.png");
    let script = repo().join("tools/browser/check_twin.mjs");
    let html = out.join("index.html").canonicalize().unwrap();
    let glb = out.join("twin.glb").canonicalize().unwrap();
    let res = Command::new("node")
        .arg(&script)
        .args([
            "--html",
            s(&html),
            "--screenshot",
            s(&shot),
            "--glb",
            s(&glb),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    let stderr = String::from_utf8_lossy(&res.stderr);
    let v: Value = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("check_twin.mjs printed no JSON ({e})\n{stdout}\n{stderr}"));
    println!("browser check: {v}");
    println!("screenshot: {}", shot.display());
    assert_eq!(v["error"], Value::Null, "{v}\n{stderr}");
    assert_eq!(v["ok"], true, "{v}\n{stderr}");
    assert_eq!(v["tagCount"].as_u64(), Some(shown as u64), "{v}");
    assert_eq!(v["markerCount"].as_u64(), Some(shown as u64), "{v}");
    assert_eq!(v["panelHasEpc"], true, "{v}");
    let clicked = v["clickedEpc"].as_str().unwrap();
    assert!(tags.iter().any(|t| t.epc.to_string() == clicked), "{v}");
    assert!(v["panelText"].as_str().unwrap().contains(clicked), "{v}");
    assert_eq!(v["consoleErrors"].as_array().map(Vec::len), Some(0), "{v}");
    assert_eq!(
        v["externalRequests"].as_array().map(Vec::len),
        Some(0),
        "{v}"
    );
    assert_eq!(v["glb"]["errors"].as_u64(), Some(0), "{v}");
    let (colours, off_background) = check_not_blank(&shot);
    println!(
        "screenshot: {colours} colours, {:.1} % of pixels off the background",
        100.0 * off_background
    );
    assert!(
        colours >= 64,
        "{colours} colours: blank-looking screenshot {}",
        shot.display()
    );
    assert!(
        off_background >= 0.05,
        "{off_background}: blank-looking screenshot {}",
        shot.display()
    );
}
