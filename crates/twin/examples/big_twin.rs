//! Write the big case as files, to time `tagtwin twin` on it and to
//! open it in a browser: a 1-million-point map (map.ply), 10 000 tags
//! (tags.csv) and 40 zones (zones.csv).
//!
//! `cargo run --release -p tagtwin-twin --example big_twin -- /tmp/big`,
//! then `tagtwin twin --cloud /tmp/big/map.ply --tags /tmp/big/tags.csv
//! --zones /tmp/big/zones.csv --out /tmp/big/twin`.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "big-twin".into()));
    tagtwin_io::create_dir_all(&out)?;
    let (cloud, tags, zones) = tagtwin_twin::synthetic::store(1_000_000, 10_000);
    tagtwin_io::write_ply_file(
        out.join("map.ply"),
        &cloud,
        tagtwin_io::PlyEncoding::BinaryLittleEndian,
    )?;
    tagtwin_io::write_tags_file(out.join("tags.csv"), &tags)?;
    tagtwin_io::write_zones_file(out.join("zones.csv"), &zones)?;
    println!(
        "wrote {} points, {} tags, {} zones into {}",
        cloud.len(),
        tags.len(),
        zones.len(),
        out.display()
    );
    Ok(())
}
