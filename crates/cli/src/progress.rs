//! Progress bars on a terminal, nothing when stderr is not a TTY; and the
//! pipeline's [`Bars`], which also time every pass for the summary.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar of `len` steps with a message, its rate and the time left;
/// hidden when not on a terminal.
pub fn bar(len: u64, msg: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(len), draw_target());
    if let Ok(style) = ProgressStyle::with_template(
        "{msg:>12} [{bar:40}] {pos}/{len} ({per_sec}, {elapsed} elapsed, ETA {eta})",
    ) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(msg.to_string());
    pb
}

/// A bar over `len` bytes (reading a file), with its rate and the time
/// left; hidden when not on a terminal.
pub fn bytes_bar(len: u64, msg: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(len), draw_target());
    if let Ok(style) = ProgressStyle::with_template(
        "{msg:>12} [{bar:40}] {bytes}/{total_bytes} ({bytes_per_sec}, ETA {eta})",
    ) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(msg.to_string());
    pb
}

fn draw_target() -> ProgressDrawTarget {
    if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    }
}

/// A reader that advances a bytes bar as it is read.
pub struct CountingReader<R> {
    inner: R,
    bar: ProgressBar,
}

impl<R> CountingReader<R> {
    /// `inner`, counted on `bar`.
    pub fn new(inner: R, bar: ProgressBar) -> Self {
        CountingReader { inner, bar }
    }
}

impl<R: std::io::Read> std::io::Read for CountingReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.bar.inc(n as u64);
        Ok(n)
    }
}

/// One pass of the pipeline over some tags, as [`Bars`] saw it.
#[derive(Clone, Debug, PartialEq)]
pub struct Pass {
    /// The stage name the pipeline gave (the method, e.g. `sar`, `pf`).
    pub stage: String,
    /// Tags in the pass.
    pub tags: usize,
    /// Wall time, seconds.
    pub secs: f64,
}

#[derive(Default)]
struct BarsState {
    bar: Option<ProgressBar>,
    current: Option<(String, usize, Instant)>,
    passes: Vec<Pass>,
}

/// Progress bars for the pipeline's passes (hidden off a terminal), and
/// the time of every pass.
#[derive(Default)]
pub struct Bars(Mutex<BarsState>);

impl Bars {
    /// The passes seen so far, in order.
    pub fn passes(&self) -> Vec<Pass> {
        self.0.lock().map(|g| g.passes.clone()).unwrap_or_default()
    }

    fn close(g: &mut BarsState) {
        if let Some(pb) = g.bar.take() {
            pb.finish_and_clear();
        }
        if let Some((stage, tags, t0)) = g.current.take() {
            g.passes.push(Pass {
                stage,
                tags,
                secs: t0.elapsed().as_secs_f64(),
            });
        }
    }
}

impl tagtwin_locate::pipeline::Progress for Bars {
    fn start(&self, stage: &str, total: usize) {
        if let Ok(mut g) = self.0.lock() {
            Self::close(&mut g);
            g.bar = Some(bar(total as u64, stage));
            g.current = Some((stage.to_string(), total, Instant::now()));
        }
    }
    fn inc(&self) {
        if let Ok(g) = self.0.lock()
            && let Some(pb) = g.bar.as_ref()
        {
            pb.inc(1);
        }
    }
    fn finish(&self) {
        if let Ok(mut g) = self.0.lock() {
            Self::close(&mut g);
        }
    }
}
