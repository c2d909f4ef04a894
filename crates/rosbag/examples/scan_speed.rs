//! Scan speed on a large MCAP of TF and odometry (the README's "Robot logs"
//! figure). Writes `PATH` if it does not exist: `/tf` (odom -> base_link,
//! 100 Hz) and `/odom` (nav_msgs Odometry with covariance, 50 Hz), values with
//! noise in every mantissa so zstd cannot shrink them away, zstd chunks of
//! 4 MiB, with a summary, until the file holds `MB` megabytes; then times one
//! pass that decodes every message (TF links and Odometry poses) on one core.
//!
//! `cargo run --release -p tagtwin-rosbag --example scan_speed -- /tmp/big.mcap 1024`
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::time::Instant;

use tagtwin_rosbag::Bag;
use tagtwin_rosbag::cdr_write::{TF_MESSAGE_DEF, odometry, tf_message};
use tagtwin_rosbag::known::{PoseType, decode_tf};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = std::path::PathBuf::from(args.get(1).map_or("/tmp/tagtwin-scan.mcap", |s| s));
    let mb: u64 = args.get(2).map_or(1024, |s| s.parse().unwrap());
    if !path.exists() {
        let t = Instant::now();
        write(&path, mb * 1_000_000);
        eprintln!(
            "wrote {} in {:.1} s",
            path.display(),
            t.elapsed().as_secs_f64()
        );
    }
    let bag = Bag::open(&path).unwrap();
    let t = Instant::now();
    let (mut links, mut odoms, mut sum) = (0u64, 0u64, 0.0f64);
    let end = bag
        .scan(&mut |_, c, _, data| {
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
        "{}: {:.1} MB, {} TF links + {} odometry messages decoded in {:.2} s: {:.0} MB/s (checksum {sum:.3})",
        path.display(),
        end.bytes as f64 / 1e6,
        links,
        odoms,
        s,
        end.bytes as f64 / 1e6 / s
    );
}

fn write(path: &std::path::Path, bytes: u64) {
    let f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(4 << 20))
        .profile("ros2")
        .create(f)
        .unwrap();
    let none = BTreeMap::new();
    let s = w
        .add_schema(
            "tf2_msgs/msg/TFMessage",
            "ros2msg",
            TF_MESSAGE_DEF.as_bytes(),
        )
        .unwrap();
    let tf = w.add_channel(s, "/tf", "cdr", &none).unwrap();
    let s = w
        .add_schema("nav_msgs/msg/Odometry", "ros2msg", b"")
        .unwrap();
    let od = w.add_channel(s, "/odom", "cdr", &none).unwrap();
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let mut noise = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let (mut k, mut written, mut seq) = (0i64, 0u64, 0u32);
    while written < bytes {
        let t = 1_700_000_000_000_000_000 + k * 10_000_000;
        let a = k as f64 * 1e-3;
        let pose = [
            a.cos() + noise(),
            a.sin() + noise(),
            noise(),
            0.0,
            0.0,
            noise(),
            1.0,
        ];
        let data = tf_message(&[(t, "odom", "base_link", pose)]);
        seq += 1;
        let h = |ch, seq| mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq,
            log_time: t as u64,
            publish_time: t as u64,
        };
        w.write_to_known_channel(&h(tf, seq), &data).unwrap();
        written += data.len() as u64 + 40;
        if k % 2 == 0 {
            let mut cov = [0.0; 36];
            for c in &mut cov {
                *c = noise();
            }
            let data = odometry(t, "odom", "base_link", pose, &cov);
            seq += 1;
            w.write_to_known_channel(&h(od, seq), &data).unwrap();
            written += data.len() as u64 + 40;
        }
        k += 1;
    }
    w.finish().unwrap();
}
