//! Print the counters of a preset run: `cargo run --release -p tagtwin-sim --example sim_stats -- retail-rack 1`.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("retail-rack", String::as_str);
    let seed = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let Some(sc) = tagtwin_sim::preset(name, seed) else {
        eprintln!("unknown preset {name}");
        std::process::exit(2);
    };
    let t = std::time::Instant::now();
    let ds = match tagtwin_sim::simulate(&sc, seed, &mut |_| {}) {
        Ok(ds) => ds,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    println!(
        "{name}: {:?} in {:.2} s",
        ds.stats,
        t.elapsed().as_secs_f64()
    );
    let per_tag = ds.reads.reads_per_tag();
    let read_tags = per_tag.iter().filter(|&&n| n > 0).count();
    println!("tags read: {read_tags} / {}", per_tag.len());
}
