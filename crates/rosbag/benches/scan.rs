//! One pass over an in-memory MCAP of TF and odometry (the file of the
//! README's speed figure, 32 MB on disk: zstd chunks of 4 MiB, noisy
//! mantissas), decoding every message as `import ros` does: throughput in
//! bytes of file per second. The 1 GB figure is the example `scan_speed`.
//!
//! `cargo bench -p tagtwin-rosbag --bench scan -- --warm-up-time 1 --measurement-time 10 --sample-size 10`
#![allow(clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use tagtwin_rosbag::ScanEnd;
use tagtwin_rosbag::known::{PoseType, decode_tf};

const FILE_BYTES: u64 = 32_000_000;

fn bench(c: &mut Criterion) {
    let mut file = std::io::Cursor::new(Vec::new());
    tagtwin_rosbag::mcap_write::write_tf_odometry(&mut file, FILE_BYTES).unwrap();
    let bytes = file.into_inner();
    let mut g = c.benchmark_group("scan");
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("mcap_tf_odometry_32MB", |b| {
        b.iter(|| {
            let mut end = ScanEnd::default();
            let mut sum = 0.0f64;
            tagtwin_rosbag::mcap_file::scan_reader(
                &bytes[..],
                "bench.mcap",
                &mut end,
                &mut |_, c, _, data| {
                    if c.topic == "/tf" {
                        for l in decode_tf(data, c.encoding).unwrap() {
                            sum += l.transform[0];
                        }
                    } else {
                        sum += PoseType::Odometry.decode(data, c.encoding).unwrap().pose[0];
                    }
                    Ok(())
                },
            )
            .unwrap();
            black_box((sum, end.bytes))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
