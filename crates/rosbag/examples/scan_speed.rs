//! Scan speed on a large MCAP of TF and odometry (the README's "Robot logs"
//! figure). Writes `PATH` if it does not exist
//! ([`tagtwin_rosbag::mcap_write::write_tf_odometry`]: `/tf` at 100 Hz and
//! `/odom` with covariance at 50 Hz, noisy mantissas, zstd chunks of 4 MiB,
//! with a summary) until the file holds `MB` megabytes on disk; then times
//! one pass that decodes every message (TF links and Odometry poses) on one
//! core, and prints the rate in MB/s of file.
//!
//! `cargo run --release -p tagtwin-rosbag --example scan_speed -- /tmp/big.mcap 1000`
#![allow(clippy::unwrap_used)]

use std::time::Instant;

use tagtwin_rosbag::Bag;
use tagtwin_rosbag::known::{PoseType, decode_tf};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = std::path::PathBuf::from(args.get(1).map_or("/tmp/tagtwin-scan.mcap", |s| s));
    let mb: u64 = args.get(2).map_or(1000, |s| s.parse().unwrap());
    if !path.exists() {
        let t = Instant::now();
        let f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&path).unwrap());
        let n = tagtwin_rosbag::mcap_write::write_tf_odometry(f, mb * 1_000_000).unwrap();
        eprintln!(
            "wrote {} ({n} messages) in {:.1} s",
            path.display(),
            t.elapsed().as_secs_f64()
        );
    }
    let bag = Bag::open(&path).unwrap();
    let t = Instant::now();
    let (mut links, mut odoms, mut msg_bytes, mut sum) = (0u64, 0u64, 0u64, 0.0f64);
    let end = bag
        .scan(&mut |_, c, _, data| {
            msg_bytes += data.len() as u64;
            if c.topic == "/tf" {
                for l in decode_tf(data, c.encoding).unwrap() {
                    sum += l.transform[0];
                    links += 1;
                }
            } else {
                let p = PoseType::Odometry.decode(data, c.encoding).unwrap();
                sum += p.pose[0];
                odoms += 1;
            }
            Ok(())
        })
        .unwrap();
    let s = t.elapsed().as_secs_f64();
    println!(
        "{}: {:.1} MB ({:.1} MB of messages), {} TF links + {} odometry messages decoded in {:.2} s: {:.0} MB/s of file, {:.0} MB/s of messages (checksum {sum:.3})",
        path.display(),
        end.bytes as f64 / 1e6,
        msg_bytes as f64 / 1e6,
        links,
        odoms,
        s,
        end.bytes as f64 / 1e6 / s,
        msg_bytes as f64 / 1e6 / s
    );
}
