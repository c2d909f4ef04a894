//! Logs cut short, in every container: an MCAP cut inside a chunk (zstd,
//! lz4, none; with and without the summary: the messages recovered are
//! exactly those complete in the part of the chunk that decodes, computed
//! here from the file's own records and the frames' block headers), a ROS 2
//! sqlite `.db3` cut
//! between or inside pages (one written here with rusqlite as rosbag2 lays
//! it out, and the real `tf_example` when the shared data is there). What
//! came before the cut is kept (a prefix of the full log's messages, not
//! empty), the cut's byte offset is the file's length, and
//! [`OnCut::Fail`] (the CLI's `--strict`) turns it into an error that
//! writes nothing. A compression the build lacks is named with its offset.
//! (ROS 1 cuts: `ros1_containers.rs`.)
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use tagtwin_rosbag::cdr_write::pose_stamped;
use tagtwin_rosbag::mcap_write::{McapChannel, McapCompression, McapSummary, write_mcap};
use tagtwin_rosbag::{Bag, BagError, Container, Encoding, ImportOptions, OnCut};

const N: usize = 3000;

fn pose_of(i: usize) -> [f64; 7] {
    let a = i as f64 * 0.01;
    let (s, c) = (a / 2.0).sin_cos();
    [a.cos() * 3.0, a.sin() * 3.0, 0.1 * a, 0.0, 0.0, s, c]
}

fn stamp(i: usize) -> i64 {
    1_000_000_000 + i as i64 * 33_333_333
}

fn pose_opts(on_cut: OnCut) -> ImportOptions {
    ImportOptions {
        pose_topic: Some("/pose".into()),
        on_cut,
        ..Default::default()
    }
}

fn poses(path: &Path) -> (Vec<(i64, [f64; 7])>, Option<tagtwin_rosbag::Cut>) {
    let imp =
        tagtwin_rosbag::collect(&Bag::open(path).unwrap(), &pose_opts(OnCut::Keep), None).unwrap();
    (imp.poses.unwrap().rows, imp.cut)
}

/// Cut `full` at each fraction: the cut is reported at the new length,
/// the poses read are a non-empty proper prefix; `--strict` refuses it and
/// writes nothing.
fn check_cuts(full: &Path, fractions: &[f64], what: &str) {
    let (all, cut) = poses(full);
    assert!(cut.is_none(), "{what}: the full file is not cut");
    assert_eq!(all.len(), N, "{what}");
    for (i, row) in all.iter().enumerate() {
        assert_eq!(*row, (stamp(i), pose_of(i)), "{what}: pose {i}");
    }
    let bytes = std::fs::read(full).unwrap();
    let dir = full.parent().unwrap();
    for &frac in fractions {
        let n = (bytes.len() as f64 * frac) as usize;
        let cut_path = dir.join(format!(
            "cut-{}",
            full.file_name().unwrap().to_string_lossy()
        ));
        std::fs::write(&cut_path, &bytes[..n]).unwrap();
        let (rows, cut) = poses(&cut_path);
        let cut =
            cut.unwrap_or_else(|| panic!("{what} at {n} of {}: no cut reported", bytes.len()));
        assert_eq!(cut.offset, n as u64, "{what} at {frac}: {}", cut.what);
        assert!(
            !rows.is_empty() && rows.len() < all.len(),
            "{what} at {frac}: {} of {} poses",
            rows.len(),
            all.len()
        );
        assert_eq!(rows[..], all[..rows.len()], "{what} at {frac}");
        // --strict: an error naming the offset, and no output folder.
        let out = dir.join("strict-out");
        let e = tagtwin_rosbag::import(
            &Bag::open(&cut_path).unwrap(),
            &pose_opts(OnCut::Fail),
            &out,
        )
        .unwrap_err();
        assert!(
            matches!(e, BagError::Truncated { offset, .. } if offset == n as u64),
            "{what} at {frac}: {e}"
        );
        assert!(e.to_string().contains(&format!("byte {n}")), "{e}");
        assert!(!out.exists(), "{what}: --strict wrote {}", out.display());
    }
}

fn write_pose_mcap(path: &Path, c: McapCompression, s: McapSummary) {
    write_pose_mcap_n(path, c, s, N, 16 * 1024);
}

fn write_pose_mcap_n(path: &Path, c: McapCompression, s: McapSummary, n: usize, chunk: u64) {
    let chans = [McapChannel {
        topic: "/pose".into(),
        type_name: "geometry_msgs/msg/PoseStamped".into(),
        definition: String::new(),
    }];
    let msgs: Vec<(usize, u64, Vec<u8>)> = (0..n)
        .map(|i| {
            (
                0,
                stamp(i) as u64,
                pose_stamped(Encoding::Cdr, stamp(i), "map", pose_of(i)),
            )
        })
        .collect();
    write_mcap(
        std::fs::File::create(path).unwrap(),
        &chans,
        &msgs,
        c,
        s,
        chunk,
    )
    .unwrap();
}

#[test]
fn a_cut_mcap_keeps_every_chunk_before_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    for (c, s) in [
        (McapCompression::Zstd, McapSummary::Full),
        (McapCompression::Lz4, McapSummary::None),
        (McapCompression::None, McapSummary::Full),
    ] {
        let p = dir.path().join(format!("{c:?}-{s:?}.mcap"));
        write_pose_mcap(&p, c, s);
        // Inside the data section: every fraction falls inside some chunk
        // (16 KiB chunks; the summary is the last few hundred bytes).
        check_cuts(&p, &[0.13, 0.5, 0.77, 0.9], &format!("mcap {c:?} {s:?}"));
    }
}

// ---- Cuts inside an MCAP chunk, against the file's own structure ----
//
// The expectation is computed here, not by the reader: the uncut file's
// records and chunks are parsed below (mcap.dev/spec), each chunk is
// decompressed whole (zstd's bulk API, the C liblz4 through the `lz4`
// crate), and its records' end offsets give which messages each
// decompressed prefix holds whole. Which part of a compressed chunk
// decodes at a cut comes from the frame's block headers parsed here (zstd:
// RFC 8878 section 3.1.1; lz4: the LZ4 frame format 1.6.x): the blocks
// complete before the cut (zstd streams a raw block's bytes too), and the
// bytes those blocks give from a reference decoder fed exactly them
// (zstd's `read::Decoder`; liblz4, while the reader uses lz4_flex).

/// One chunk record of an uncut MCAP, as parsed here.
struct ChunkAt {
    /// The record's first byte (its opcode).
    start: usize,
    /// Where its records' (compressed) bytes start, and how many.
    records_at: usize,
    records_len: usize,
    compression: String,
    /// The end offset of each record in the decompressed records, and
    /// whether it is a message (opcode 0x05).
    ends: Vec<(usize, bool)>,
    /// Messages in the chunks before this one.
    before: usize,
}

fn le64(b: &[u8], i: usize) -> usize {
    u64::from_le_bytes(b[i..i + 8].try_into().unwrap()) as usize
}

fn le32(b: &[u8], i: usize) -> usize {
    u32::from_le_bytes(b[i..i + 4].try_into().unwrap()) as usize
}

fn lz4_c_decode(frame: &[u8]) -> Vec<u8> {
    use std::io::Read;
    let mut out = Vec::new();
    // A frame cut short: liblz4 gives what its complete blocks hold and
    // then reports the end of input (or an error); either way `out` has it.
    let _ = lz4::Decoder::new(frame).unwrap().read_to_end(&mut out);
    out
}

fn zstd_stream_decode(frame: &[u8]) -> Vec<u8> {
    use std::io::Read;
    let mut out = Vec::new();
    let _ = zstd::stream::read::Decoder::with_buffer(frame)
        .unwrap()
        .read_to_end(&mut out);
    out
}

fn chunks_of(bytes: &[u8]) -> Vec<ChunkAt> {
    assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
    let mut out = Vec::new();
    let mut messages = 0;
    let mut i = 8;
    loop {
        let (op, len) = (bytes[i], le64(bytes, i + 1));
        let body = &bytes[i + 9..i + 9 + len];
        if op == 0x02 {
            break;
        }
        if op == 0x06 {
            let size = le64(body, 16);
            let clen = le32(body, 28);
            let compression = String::from_utf8(body[32..32 + clen].to_vec()).unwrap();
            let records_len = le64(body, 32 + clen);
            let records_at = i + 9 + 40 + clen;
            let data = &bytes[records_at..records_at + records_len];
            let inner = match compression.as_str() {
                "" => data.to_vec(),
                "zstd" => zstd::bulk::decompress(data, size).unwrap(),
                "lz4" => lz4_c_decode(data),
                c => panic!("compression {c}"),
            };
            assert_eq!(inner.len(), size);
            let mut ends = Vec::new();
            let mut j = 0;
            while j < inner.len() {
                let e = j + 9 + le64(&inner, j + 1);
                ends.push((e, inner[j] == 0x05));
                j = e;
            }
            assert_eq!(j, inner.len());
            let n = ends.iter().filter(|e| e.1).count();
            out.push(ChunkAt {
                start: i,
                records_at,
                records_len,
                compression,
                ends,
                before: messages,
            });
            messages += n;
        }
        i += 9 + len;
    }
    out
}

/// The blocks of a compressed chunk's frame: the end of each (offset in
/// the frame, after its block checksum if any), whether the decoder
/// streams its bytes before it is complete (zstd raw blocks), and where
/// its content starts.
struct Block {
    content_at: usize,
    end: usize,
    streamed: bool,
}

fn zstd_blocks(f: &[u8]) -> Vec<Block> {
    assert_eq!(&f[..4], &[0x28, 0xb5, 0x2f, 0xfd], "a zstd frame");
    let fhd = f[4];
    let single = (fhd >> 5) & 1 == 1;
    let fcs = match fhd >> 6 {
        0 => usize::from(single),
        1 => 2,
        2 => 4,
        _ => 8,
    };
    let did = [0, 1, 2, 4][usize::from(fhd & 3)];
    let mut i = 5 + usize::from(!single) + did + fcs;
    let mut blocks = Vec::new();
    loop {
        let h = usize::from(f[i]) | usize::from(f[i + 1]) << 8 | usize::from(f[i + 2]) << 16;
        let (last, kind, size) = (h & 1 == 1, (h >> 1) & 3, h >> 3);
        assert_ne!(kind, 3, "a reserved block type");
        let content = if kind == 1 { 1 } else { size };
        blocks.push(Block {
            content_at: i + 3,
            end: i + 3 + content,
            streamed: kind == 0,
        });
        i += 3 + content;
        if last {
            break;
        }
    }
    let checksum = (fhd >> 2) & 1 == 1;
    assert_eq!(
        i + 4 * usize::from(checksum),
        f.len(),
        "one frame per chunk"
    );
    blocks
}

fn lz4_blocks(f: &[u8]) -> Vec<Block> {
    assert_eq!(&f[..4], &[0x04, 0x22, 0x4d, 0x18], "an lz4 frame");
    let flg = f[4];
    let block_checksum = 4 * usize::from((flg >> 4) & 1);
    let content_size = 8 * usize::from((flg >> 3) & 1);
    let content_checksum = 4 * usize::from((flg >> 2) & 1);
    let dict = 4 * usize::from(flg & 1);
    let mut i = 4 + 2 + content_size + dict + 1;
    let mut blocks = Vec::new();
    loop {
        let w = le32(f, i);
        if w == 0 {
            i += 4;
            break;
        }
        let size = w & 0x7fff_ffff;
        blocks.push(Block {
            content_at: i + 4,
            end: i + 4 + size + block_checksum,
            // lz4_flex reads a whole block, raw or not, before it gives it.
            streamed: false,
        });
        i += 4 + size + block_checksum;
    }
    assert_eq!(i + content_checksum, f.len(), "one frame per chunk");
    blocks
}

/// How many bytes of a chunk's records decode when `present` bytes of its
/// (compressed) records are in the file.
fn decodable(bytes: &[u8], ch: &ChunkAt, present: usize) -> usize {
    let f = &bytes[ch.records_at..ch.records_at + ch.records_len];
    let present = present.min(f.len());
    type Decode = fn(&[u8]) -> Vec<u8>;
    let (blocks, decode): (Vec<Block>, Decode) = match ch.compression.as_str() {
        "" => return present,
        "zstd" => (zstd_blocks(f), zstd_stream_decode),
        "lz4" => (lz4_blocks(f), lz4_c_decode),
        c => panic!("compression {c}"),
    };
    let k = blocks.iter().take_while(|b| b.end <= present).count();
    let mut d = if k == 0 {
        0
    } else {
        decode(&f[..blocks[k - 1].end]).len()
    };
    if let Some(b) = blocks.get(k)
        && b.streamed
    {
        d += present.saturating_sub(b.content_at);
    }
    d
}

/// The cut points inside and around chunk `ch`, with the messages a
/// reader must recover from it at each (`None`: the cut is not inside
/// the chunk's data, so the chunk is not partial).
fn cuts_in_chunk(bytes: &[u8], ch: &ChunkAt) -> Vec<(usize, usize, Option<usize>, usize)> {
    let f = &bytes[ch.records_at..ch.records_at + ch.records_len];
    // Offsets in the compressed records: block ends -1/0/+1 and mid
    // blocks, or (none) record ends -1/0/+1 and a few fractions.
    let mut at: Vec<usize> = vec![0, 1, ch.records_len / 3, ch.records_len - 1];
    let ends: Vec<usize> = match ch.compression.as_str() {
        "" => ch.ends.iter().step_by(97).map(|e| e.0).collect(),
        "zstd" => zstd_blocks(f).iter().map(|b| b.end).collect(),
        _ => lz4_blocks(f).iter().map(|b| b.end).collect(),
    };
    let mut prev = 0;
    for e in ends {
        at.extend([e - 1, e, e + 1, (prev + e) / 2]);
        prev = e;
    }
    at.retain(|&a| a < ch.records_len);
    at.sort_unstable();
    at.dedup();
    let mut out = Vec::new();
    // In the record's header, in the chunk's fields before its records.
    out.push((ch.start + 5, ch.before, None, 0));
    out.push((ch.records_at - 3, ch.before, Some(0), 0));
    for a in at {
        let d = decodable(bytes, ch, a);
        let m = ch.ends.iter().filter(|e| e.1 && e.0 <= d).count();
        out.push((ch.records_at + a, ch.before + m, Some(m), d));
    }
    // The chunk whole, the file ending right after it.
    let all = ch.ends.iter().filter(|e| e.1).count();
    out.push((ch.records_at + ch.records_len, ch.before + all, None, 0));
    out
}

#[test]
fn a_cut_inside_an_mcap_chunk_keeps_the_complete_records_that_decode() {
    const M: usize = 6000;
    let dir = tempfile::tempdir().unwrap();
    let mut imports = 0;
    for c in [
        McapCompression::Zstd,
        McapCompression::Lz4,
        McapCompression::None,
    ] {
        for s in [McapSummary::Full, McapSummary::None] {
            let what = format!("mcap {c:?} {s:?}");
            let p = dir.path().join(format!("{c:?}-{s:?}.mcap"));
            // 256 KiB chunks: several zstd blocks (at most 128 KiB each)
            // and lz4 blocks (64 KiB) per chunk.
            write_pose_mcap_n(&p, c, s, M, 256 * 1024);
            let bytes = std::fs::read(&p).unwrap();
            let (all, cut) = poses(&p);
            assert!(cut.is_none(), "{what}");
            assert_eq!(all.len(), M, "{what}");
            let chunks = chunks_of(&bytes);
            assert!(chunks.len() >= 3, "{what}: {} chunks", chunks.len());
            let cut_path = dir.path().join("cut.mcap");
            let mut blocks_seen = 0;
            // Cuts that recover some but not all of their chunk's messages.
            let mut partial = 0;
            for ch in [&chunks[1], chunks.last().unwrap()] {
                if !ch.compression.is_empty() {
                    let f = &bytes[ch.records_at..ch.records_at + ch.records_len];
                    let b = if ch.compression == "zstd" {
                        zstd_blocks(f)
                    } else {
                        lz4_blocks(f)
                    };
                    blocks_seen += b.len();
                }
                let in_chunk = ch.ends.iter().filter(|e| e.1).count();
                for (n, want, want_chunk, decoded) in cuts_in_chunk(&bytes, ch) {
                    partial += usize::from(want_chunk.is_some_and(|m| m > 0 && m < in_chunk));
                    std::fs::write(&cut_path, &bytes[..n]).unwrap();
                    let (rows, cut) = poses(&cut_path);
                    imports += 1;
                    let at = format!("{what}, chunk at byte {}, cut at {n}", ch.start);
                    let cut = cut.unwrap_or_else(|| panic!("{at}: no cut reported"));
                    assert_eq!(cut.offset, n as u64, "{at}: {}", cut.what);
                    assert_eq!(
                        cut.chunk_messages,
                        want_chunk.map(|m| m as u64),
                        "{at}: {}",
                        cut.what
                    );
                    assert_eq!(rows.len(), want, "{at}: {}", cut.what);
                    for (i, (got, full)) in rows.iter().zip(&all).enumerate() {
                        assert_eq!(got.0, full.0, "{at}: stamp {i}");
                        for k in 0..7 {
                            assert!((got.1[k] - full.1[k]).abs() <= 1e-9, "{at}: pose {i}");
                        }
                    }
                    if let Some(m) = want_chunk
                        && n >= ch.records_at
                    {
                        let text = format!(
                            "the chunk at byte {} ({}) is cut short; {decoded} bytes of its records decode from the part present, and the {m} message(s)",
                            ch.start,
                            if ch.compression.is_empty() {
                                "none"
                            } else {
                                &ch.compression
                            }
                        );
                        assert!(cut.what.contains(&text), "{at}: {}", cut.what);
                    }
                }
            }
            if c != McapCompression::None {
                // Several blocks a chunk, or the cuts would test little.
                assert!(blocks_seen >= 4, "{what}: {blocks_seen} blocks");
            }
            assert!(
                partial >= 5,
                "{what}: {partial} cuts recover part of a chunk"
            );
            eprintln!(
                "{what}: {blocks_seen} blocks in the two chunks cut, {partial} cuts recover part of their chunk"
            );
            // --strict: a cut in mid-chunk is an error naming its offset,
            // and nothing is written.
            let n = chunks[1].records_at + chunks[1].records_len / 2;
            std::fs::write(&cut_path, &bytes[..n]).unwrap();
            let out = dir.path().join("strict-out");
            let e = tagtwin_rosbag::import(
                &Bag::open(&cut_path).unwrap(),
                &pose_opts(OnCut::Fail),
                &out,
            )
            .unwrap_err();
            assert!(
                matches!(e, BagError::Truncated { offset, .. } if offset == n as u64),
                "{what}: {e}"
            );
            assert!(!out.exists(), "{what}: --strict wrote {}", out.display());
        }
    }
    eprintln!("{imports} cut imports checked");
}

/// A rosbag2 sqlite file: the tables rosbag2 (Humble) creates, one topic.
fn write_db3(path: &Path) {
    write_db3_in_order(path, |i| i);
}

/// The same, row `i` (id `i + 1`) holding message `order(i)`.
fn write_db3_in_order(path: &Path, order: impl Fn(usize) -> usize) {
    let db = rusqlite::Connection::open(path).unwrap();
    db.execute_batch(
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
         CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
             serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
             timestamp INTEGER NOT NULL, data BLOB NOT NULL);
         CREATE INDEX timestamp_idx ON messages (timestamp ASC);
         INSERT INTO schema VALUES (3, 'humble');
         INSERT INTO topics VALUES (1, '/pose', 'geometry_msgs/msg/PoseStamped', 'cdr', '');",
    )
    .unwrap();
    db.execute_batch("BEGIN").unwrap();
    for i in (0..N).map(order) {
        db.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (1, ?1, ?2)",
            rusqlite::params![
                stamp(i),
                pose_stamped(Encoding::Cdr, stamp(i), "map", pose_of(i))
            ],
        )
        .unwrap();
    }
    db.execute_batch("COMMIT").unwrap();
}

#[test]
fn a_cut_sqlite_bag_keeps_the_rows_before_the_missing_pages() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("bag");
    std::fs::create_dir(&folder).unwrap();
    let p = folder.join("bag_0.db3");
    write_db3(&p);
    assert_eq!(Bag::open(&p).unwrap().container, Container::Ros2Sqlite);
    // 4096-byte pages: 0.5 cuts between pages or inside one, 0.3 and 0.8 inside.
    check_cuts(&p, &[0.3, 0.5, 0.8], "db3");
}

/// Rows written out of time order, the file cut: the rows before the
/// missing pages (a prefix of the rows in id order, as the row order
/// gives) come in timestamp order, as rosbag2's reader orders messages.
#[test]
fn a_cut_sqlite_bag_gives_its_rows_by_timestamp() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("shuffled.db3");
    // Row i holds message 7919 i mod N (7919 is prime: a permutation).
    let order = |i: usize| (i * 7919) % N;
    write_db3_in_order(&p, order);
    let bytes = std::fs::read(&p).unwrap();
    for frac in [0.4, 0.7] {
        let n = (bytes.len() as f64 * frac) as usize;
        let cut_path = dir.path().join("cut.db3");
        std::fs::write(&cut_path, &bytes[..n]).unwrap();
        let mut times = Vec::new();
        let end = Bag::open(&cut_path)
            .unwrap()
            .scan(&mut |_, _, t, _| {
                times.push(t);
                Ok(())
            })
            .unwrap();
        assert_eq!(end.cut.as_ref().map(|c| c.offset), Some(n as u64));
        let k = times.len();
        assert!(k > 100 && k < N, "{frac}: {k} rows");
        let mut want: Vec<u64> = (0..k).map(|i| stamp(order(i)) as u64).collect();
        assert!(
            want.windows(2).any(|w| w[1] < w[0]),
            "the rows are out of time order"
        );
        want.sort_unstable();
        assert_eq!(times, want, "{frac}");
    }
}

fn shared(name: &str) -> Option<PathBuf> {
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Some(r) = std::env::var_os("TAGTWIN_SHARED_DATA") {
        roots.push(r.into());
    }
    roots.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    roots
        .into_iter()
        .map(|r| r.join("ros").join(name))
        .find(|p| p.exists())
}

#[test]
fn the_real_sqlite_bag_cut_short_keeps_a_prefix() {
    let Some(src) = shared("tf_example/tf_example.db3") else {
        if std::env::var_os("TAGTWIN_REQUIRE_DATA").is_some_and(|v| v == "1") {
            panic!("ros/tf_example not found and TAGTWIN_REQUIRE_DATA=1");
        }
        eprintln!("skipping: ros/tf_example not found (set TAGTWIN_SHARED_DATA)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(&src).unwrap();
    let opts = ImportOptions {
        tf: Some(("odom".into(), "base_link".into())),
        ..Default::default()
    };
    let full = dir.path().join("full.db3");
    std::fs::write(&full, &bytes).unwrap();
    let all = tagtwin_rosbag::collect(&Bag::open(&full).unwrap(), &opts, None).unwrap();
    assert!(all.cut.is_none());
    let all = all.poses.unwrap().rows;
    assert_eq!(all.len(), 517);
    let n = bytes.len() * 3 / 4 + 100;
    let cut = dir.path().join("cut.db3");
    std::fs::write(&cut, &bytes[..n]).unwrap();
    let imp = tagtwin_rosbag::collect(&Bag::open(&cut).unwrap(), &opts, None).unwrap();
    let c = imp.cut.expect("cut reported");
    assert_eq!(c.offset, n as u64, "{}", c.what);
    let rows = imp.poses.unwrap().rows;
    assert!(
        !rows.is_empty() && rows.len() < all.len(),
        "{} rows",
        rows.len()
    );
    assert_eq!(rows[..], all[..rows.len()]);
}

#[test]
fn an_mcap_chunk_compression_the_build_lacks_is_named_with_its_offset() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("z.mcap");
    write_pose_mcap(&p, McapCompression::Lz4, McapSummary::None);
    let mut b = std::fs::read(&p).unwrap();
    // A chunk record's compression string: u32 length 3, "lz4" -> "bz2".
    let i = b.windows(7).position(|w| w == b"\x03\0\0\0lz4").unwrap();
    b[i + 4..i + 7].copy_from_slice(b"bz2");
    std::fs::write(&p, &b).unwrap();
    let e = tagtwin_rosbag::collect(&Bag::open(&p).unwrap(), &pose_opts(OnCut::Keep), None)
        .unwrap_err();
    let m = e.to_string();
    assert!(
        matches!(e, BagError::Compression { .. })
            && m.contains("'bz2'")
            && m.contains("none, zstd, lz4"),
        "{m}"
    );
    assert!(m.contains("byte "), "{m}");
}

#[test]
fn a_compressed_sqlite_bag_is_named_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("bag");
    std::fs::create_dir(&folder).unwrap();
    write_db3(&folder.join("bag_0.db3"));
    std::fs::write(
        folder.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  compression_format: zstd\n  compression_mode: FILE\n",
    )
    .unwrap();
    let e = tagtwin_rosbag::collect(&Bag::open(&folder).unwrap(), &pose_opts(OnCut::Keep), None)
        .unwrap_err();
    let m = e.to_string();
    assert!(
        matches!(e, BagError::Compression { .. })
            && m.contains("'zstd'")
            && m.contains("metadata.yaml"),
        "{m}"
    );
}

#[test]
fn a_type_that_cannot_serve_is_named_with_the_supported_ones() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("p.mcap");
    write_pose_mcap(&p, McapCompression::Zstd, McapSummary::Full);
    let bag = Bag::open(&p).unwrap();
    let run = |o: ImportOptions| tagtwin_rosbag::collect(&bag, &o, None).unwrap_err();
    let e = run(ImportOptions {
        image_topic: Some("/pose".into()),
        ..Default::default()
    });
    let m = e.to_string();
    assert!(
        matches!(e, BagError::UnsupportedType { .. })
            && m.contains("geometry_msgs/msg/PoseStamped")
            && m.contains("--image-topic")
            && m.contains("sensor_msgs/Image, sensor_msgs/CompressedImage"),
        "{m}"
    );
    let e = run(ImportOptions {
        camera_info_topic: Some("/pose".into()),
        ..Default::default()
    });
    let m = e.to_string();
    assert!(
        m.contains("--camera-info-topic") && m.contains("sensor_msgs/CameraInfo"),
        "{m}"
    );
    // Reads from a topic whose log carries no definition: say so.
    let e = run(ImportOptions {
        reads_topic: Some("/pose".into()),
        reads_map: Some("epc=frame".parse().unwrap()),
        ..Default::default()
    });
    let m = e.to_string();
    assert!(
        matches!(e, BagError::Definition { .. }) && m.contains("carries no definition"),
        "{m}"
    );
}

/// Damage anywhere gives a result or an error, never a panic: 150 copies
/// of an MCAP (zstd and none), a ROS 1 bag (lz4 and none) and a `.db3`,
/// each with 1-8 bytes overwritten at positions from a fixed xorshift,
/// imported for poses and for reads.
#[test]
fn damaged_logs_never_panic() {
    use tagtwin_rosbag::ros1_write::{Ros1Compression, Ros1Connection, write_ros1_bag};
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for (name, c) in [
        ("z.mcap", McapCompression::Zstd),
        ("n.mcap", McapCompression::None),
    ] {
        let p = dir.path().join(name);
        write_pose_mcap(&p, c, McapSummary::Full);
        files.push(p);
    }
    for (name, c) in [
        ("l.bag", Ros1Compression::Lz4),
        ("n.bag", Ros1Compression::None),
    ] {
        let p = dir.path().join(name);
        let conns = [Ros1Connection {
            topic: "/pose".into(),
            type_name: "geometry_msgs/PoseStamped".into(),
            definition: "Header header\ngeometry_msgs/Pose pose\n".into(),
        }];
        let msgs: Vec<(usize, u64, Vec<u8>)> = (0..N)
            .map(|i| {
                (
                    0,
                    stamp(i) as u64,
                    pose_stamped(Encoding::Ros1, stamp(i), "map", pose_of(i)),
                )
            })
            .collect();
        let mut f = std::fs::File::create(&p).unwrap();
        write_ros1_bag(&mut f, &conns, &msgs, c, 8 * 1024).unwrap();
        files.push(p);
    }
    let db = dir.path().join("d.db3");
    write_db3(&db);
    files.push(db);
    // Poses (the hand decoder), and reads through the bag's definition
    // (the ROS 1 bag's; the MCAP and db3 carry none and fail early).
    let opts = [
        pose_opts(OnCut::Keep),
        ImportOptions {
            reads_topic: Some("/pose".into()),
            reads_map: Some(
                "epc=header.frame_id,rssi_dbm=pose.position.x"
                    .parse()
                    .unwrap(),
            ),
            ..Default::default()
        },
    ];
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let (mut ok, mut err) = (0, 0);
    for src in &files {
        let bytes = std::fs::read(src).unwrap();
        let p = dir.path().join(format!(
            "bad-{}",
            src.file_name().unwrap().to_string_lossy()
        ));
        for _ in 0..30 {
            let mut b = bytes.clone();
            for _ in 0..1 + next() % 8 {
                let i = (next() % b.len() as u64) as usize;
                b[i] = next() as u8;
            }
            std::fs::write(&p, &b).unwrap();
            for o in &opts {
                let r = Bag::open(&p).and_then(|bag| tagtwin_rosbag::collect(&bag, o, None));
                if r.is_ok() { ok += 1 } else { err += 1 }
            }
        }
    }
    assert_eq!(ok + err, 300);
    eprintln!("{ok} imported, {err} refused");
}
