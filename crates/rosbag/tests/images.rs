//! `--image-topic` for every sensor_msgs/Image encoding the importer writes
//! (mono8, mono16 both byte orders, rgb8, bgr8, rgba8, bgra8, with padded
//! rows) and for CompressedImage (PNG and JPEG bytes), in a ROS 1 bag and
//! in an MCAP; 16UC1 (depth) and an unknown encoding are counted and
//! skipped. References: the pixels built here, read back from the PNGs the
//! import wrote (mono16 as cv_bridge scales it to mono8, round(v / 257)).
#![allow(clippy::unwrap_used)]

use std::path::Path;

use tagtwin_core::GrayImage;
use tagtwin_rosbag::cdr_write::{ImageMsg, compressed_image, image};
use tagtwin_rosbag::mcap_write::{McapChannel, McapCompression, McapSummary, write_mcap};
use tagtwin_rosbag::ros1_write::{Ros1Compression, Ros1Connection, write_ros1_bag};
use tagtwin_rosbag::{Bag, Encoding, ImportOptions};

const W: u32 = 3;
const H: u32 = 2;

/// The test picture: pixel (r, c) has red 10 r + c, green 100 + r, blue 200 + c.
fn rgb(r: u32, c: u32) -> [u8; 3] {
    [(10 * r + c) as u8, (100 + r) as u8, (200 + c) as u8]
}

/// One raw image: encoding, bytes per pixel, big-endian, pixel bytes of (r, c).
type Raw = (&'static str, usize, bool, fn(u32, u32) -> Vec<u8>);

fn raw_kinds() -> Vec<Raw> {
    vec![
        ("mono8", 1, false, |r, c| vec![rgb(r, c)[0]]),
        // mono16: 16-bit values that cv_bridge's mono16 -> mono8
        // (round(v / 257)) turns into the test value, and whose high byte
        // is not it (see `mono16_of`).
        ("mono16", 2, false, |r, c| {
            mono16_of(rgb(r, c)[0]).to_le_bytes().to_vec()
        }),
        ("mono16", 2, true, |r, c| {
            mono16_of(rgb(r, c)[0]).to_be_bytes().to_vec()
        }),
        ("rgb8", 3, false, |r, c| rgb(r, c).to_vec()),
        ("bgr8", 3, false, |r, c| {
            let p = rgb(r, c);
            vec![p[2], p[1], p[0]]
        }),
        ("rgba8", 4, false, |r, c| {
            let p = rgb(r, c);
            vec![p[0], p[1], p[2], 77]
        }),
        ("bgra8", 4, false, |r, c| {
            let p = rgb(r, c);
            vec![p[2], p[1], p[0], 77]
        }),
        ("16UC1", 2, false, |r, c| vec![0, rgb(r, c)[0]]),
        ("bayer_rggb8", 1, false, |r, c| vec![rgb(r, c)[0]]),
    ]
}

/// A mono16 value that is `t` in 8 bits as cv_bridge converts it:
/// 257 t - 128 is t - 0.498 in units of 257, so it rounds to t, while its
/// high byte is t - 1 (for 1 <= t < 128); 0 is 128 (0.498).
fn mono16_of(t: u8) -> u16 {
    let t = u16::from(t);
    if t == 0 { 128 } else { 257 * t - 128 }
}

#[test]
fn mono16_pixels_are_scaled_as_cv_bridge_does() {
    // The test picture's values differ from the high bytes of their
    // mono16 values (so taking the high byte would fail `check`).
    let differs = (0..H)
        .flat_map(|r| (0..W).map(move |c| rgb(r, c)[0]))
        .filter(|&t| (mono16_of(t) >> 8) as u8 != t)
        .count();
    assert_eq!(differs, 5, "every test value but 0");
    // Every 16-bit value against cv_bridge's double-precision scaling
    // (convertTo with alpha 255 / 65535, OpenCV's round to nearest even).
    for v in 0..=u16::MAX {
        let want = (f64::from(v) * (255.0 / 65535.0)).round_ties_even() as u8;
        assert_eq!(tagtwin_rosbag::images::mono16_to_8(v), want, "{v}");
    }
}

/// A raw image message with rows padded by 5 bytes.
fn raw_msg(enc: Encoding, k: &Raw, t_ns: i64) -> Vec<u8> {
    let (name, bpp, big, px) = *k;
    let step = W as usize * bpp + 5;
    let mut data = Vec::new();
    for r in 0..H {
        for c in 0..W {
            data.extend(px(r, c));
        }
        data.extend([0xee; 5]);
    }
    assert_eq!(data.len(), step * H as usize);
    image(
        enc,
        &ImageMsg {
            stamp_ns: t_ns,
            frame: "cam",
            height: H,
            width: W,
            image_encoding: name,
            is_bigendian: big,
            step: step as u32,
            pixels: &data,
        },
    )
}

fn png_bytes() -> Vec<u8> {
    let img = GrayImage {
        width: W,
        height: H,
        data: (0..H)
            .flat_map(|r| (0..W).map(move |c| rgb(r, c)[0]))
            .collect(),
    };
    let mut b = Vec::new();
    tagtwin_io::write_gray_png(&mut b, &img).unwrap();
    b
}

const JPEG: &[u8] = &[0xff, 0xd8, 0xff, 0xe0, 1, 2, 3, 0xff, 0xd9];

/// Topics: `/img/<i>` per raw kind, then `/png`, `/jpeg`; three frames each
/// at 1, 2, 3 s (+ i ns).
/// `(topic, type)` of each connection, and `(connection, log time, data)`.
type Log = (Vec<(String, String)>, Vec<(usize, u64, Vec<u8>)>);

fn messages(enc: Encoding) -> Log {
    let mut topics = Vec::new();
    let mut msgs = Vec::new();
    let kinds = raw_kinds();
    for (i, k) in kinds.iter().enumerate() {
        topics.push((format!("/img/{i}"), "sensor_msgs/Image".to_string()));
        for f in 1..=3i64 {
            let t = f * 1_000_000_000 + i as i64;
            msgs.push((i, t as u64, raw_msg(enc, k, t)));
        }
    }
    let n = kinds.len();
    topics.push(("/png".into(), "sensor_msgs/CompressedImage".into()));
    topics.push(("/jpeg".into(), "sensor_msgs/CompressedImage".into()));
    for f in 1..=3i64 {
        let t = f * 1_000_000_000;
        msgs.push((
            n,
            t as u64,
            compressed_image(enc, t, "cam", "mono8; png compressed", &png_bytes()),
        ));
        msgs.push((
            n + 1,
            t as u64,
            compressed_image(enc, t, "cam", "jpeg", JPEG),
        ));
    }
    msgs.sort_by_key(|m| m.1);
    (topics, msgs)
}

fn write_bag(path: &Path) {
    let (topics, msgs) = messages(Encoding::Ros1);
    let conns: Vec<Ros1Connection> = topics
        .into_iter()
        .map(|(topic, ty)| Ros1Connection {
            topic,
            type_name: ty,
            definition: String::new(),
        })
        .collect();
    let mut f = std::fs::File::create(path).unwrap();
    write_ros1_bag(&mut f, &conns, &msgs, Ros1Compression::Bz2, 300).unwrap();
}

fn write_mcap_file(path: &Path) {
    let (topics, msgs) = messages(Encoding::Cdr);
    let chans: Vec<McapChannel> = topics
        .into_iter()
        .map(|(topic, ty)| McapChannel {
            topic,
            type_name: ty.replacen('/', "/msg/", 1),
            definition: String::new(),
        })
        .collect();
    let f = std::fs::File::create(path).unwrap();
    write_mcap(
        f,
        &chans,
        &msgs,
        McapCompression::Lz4,
        McapSummary::None,
        400,
    )
    .unwrap();
}

fn import_topic(bag: &Bag, topic: &str, out: &Path) -> tagtwin_rosbag::Imported {
    tagtwin_rosbag::import(
        bag,
        &ImportOptions {
            image_topic: Some(topic.into()),
            ..Default::default()
        },
        out,
    )
    .unwrap()
}

fn check(bag_path: &Path, what: &str) {
    let bag = Bag::open(bag_path).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (i, k) in raw_kinds().iter().enumerate() {
        let out = dir.path().join(format!("raw{i}"));
        let imp = import_topic(&bag, &format!("/img/{i}"), &out);
        let frames = tagtwin_io::read_frames_dir(out.join("frames")).unwrap();
        let name = k.0;
        if matches!(name, "16UC1" | "bayer_rggb8") {
            assert!(frames.is_empty(), "{what} {name}");
            assert_eq!(imp.frames_skipped.get(name), Some(&3), "{what} {name}");
            continue;
        }
        assert_eq!(frames.len(), 3, "{what} {name}");
        for (f, fr) in frames.iter().enumerate() {
            let want_t = (f + 1) as f64 + i as f64 * 1e-9;
            assert!((fr.time_s - want_t).abs() < 1e-12, "{what} {name}: {fr:?}");
            let path = out.join("frames").join(&fr.file);
            if name.starts_with("mono") {
                let g = tagtwin_io::read_gray_image_file(&path).unwrap();
                let want: Vec<u8> = (0..H)
                    .flat_map(|r| (0..W).map(move |c| rgb(r, c)[0]))
                    .collect();
                assert_eq!((g.width, g.height, &g.data), (W, H, &want), "{what} {name}");
            } else {
                let g = tagtwin_io::read_rgb_png_file(&path).unwrap();
                let want: Vec<u8> = (0..H)
                    .flat_map(|r| (0..W).flat_map(move |c| rgb(r, c)))
                    .collect();
                assert_eq!((g.width, g.height, &g.data), (W, H, &want), "{what} {name}");
            }
        }
    }
    // CompressedImage: the bytes as they came, named by their format.
    for (topic, ext, bytes) in [
        ("/png", "png", png_bytes()),
        ("/jpeg", "jpg", JPEG.to_vec()),
    ] {
        let out = dir.path().join(&topic[1..]);
        import_topic(&bag, topic, &out);
        let frames = tagtwin_io::read_frames_dir(out.join("frames")).unwrap();
        assert_eq!(frames.len(), 3, "{what} {topic}");
        for fr in &frames {
            assert!(fr.file.ends_with(ext), "{what} {topic}: {}", fr.file);
            assert_eq!(
                std::fs::read(out.join("frames").join(&fr.file)).unwrap(),
                bytes,
                "{what} {topic}"
            );
        }
    }
}

#[test]
fn every_image_encoding_from_a_ros1_bag() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("img.bag");
    write_bag(&p);
    check(&p, "ros1");
}

#[test]
fn every_image_encoding_from_an_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("img.mcap");
    write_mcap_file(&p);
    check(&p, "mcap");
}

#[test]
fn an_image_shorter_than_its_rows_is_counted_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("short.bag");
    let mut msg = raw_msg(Encoding::Ros1, &raw_kinds()[3], 1_000_000_000);
    // Claim 1000 rows: the data holds 2.
    let enc_at = msg.windows(4).position(|w| w == b"rgb8").unwrap();
    let h_at = enc_at - 4 - 8;
    msg[h_at..h_at + 4].copy_from_slice(&1000u32.to_le_bytes());
    let conns = [Ros1Connection {
        topic: "/img".into(),
        type_name: "sensor_msgs/Image".into(),
        definition: String::new(),
    }];
    let mut f = std::fs::File::create(&p).unwrap();
    write_ros1_bag(
        &mut f,
        &conns,
        &[(0, 1_000_000_000, msg)],
        Ros1Compression::None,
        1000,
    )
    .unwrap();
    let out = dir.path().join("out");
    let imp = import_topic(&Bag::open(&p).unwrap(), "/img", &out);
    assert_eq!(imp.frames.unwrap().len(), 0);
    let (k, n) = imp.frames_skipped.iter().next().unwrap();
    assert!(k.contains("shorter than 1000 rows") && *n == 1, "{k}");
}
