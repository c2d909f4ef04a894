//! Impinj Speedway (R420) logs exported by sllurp as CSV.
//!
//! Columns, found by name: `timestamp` (epoch seconds, or ISO 8601 such as
//! `2025-03-01 12:34:56.789` or `2025-03-01T12:34:56.789`, read as UTC unless
//! it carries `Z` or an offset like `+02:00`), `epc` (a Python bytes literal
//! `b'3034...'` or plain hex), and optionally `antenna`, `rssi` (dBm),
//! `phase_angle` (raw 0..4095, turned into radians by ×2π/4096) and
//! `channel_index` (1-based hop-table index, turned into a frequency with
//! [`ImpinjOptions`]). `reader` and `doppler_frequency` are ignored.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use tagtwin_core::{Antenna, Device, PhaseSign, Read, ReadLog, ReaderConfig, TagId};

use crate::csvx::Table;
use crate::error::IoError;
use crate::input::{read_input, text};
use crate::ranges;

/// The hop table that maps `channel_index` to a carrier frequency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImpinjOptions {
    /// Frequency of channel index 1, Hz (FCC: 902.75 MHz).
    pub first_channel_hz: f64,
    /// Spacing between consecutive channels, Hz (FCC: 0.5 MHz).
    pub channel_step_hz: f64,
    /// Channels in the hop table (FCC: 50); a larger `channel_index` is
    /// an error.
    pub channels: u32,
}

impl Default for ImpinjOptions {
    fn default() -> Self {
        ImpinjOptions {
            first_channel_hz: 902.75e6,
            channel_step_hz: 0.5e6,
            channels: 50,
        }
    }
}

impl ImpinjOptions {
    /// Carrier frequency of 1-based channel `index`.
    pub fn frequency_hz(&self, index: u32) -> f64 {
        self.first_channel_hz + self.channel_step_hz * f64::from(index.saturating_sub(1))
    }
}

/// What an import produced.
#[derive(Clone, Debug, PartialEq)]
pub struct ImpinjImport {
    /// The reads, files concatenated in name order, rows in file order.
    pub log: ReadLog,
    /// A device suggestion: phase period 2π, phase sign +1, one default
    /// antenna (identity pose; fill in the real poses) per port seen.
    pub device: Device,
    /// Each imported file and its number of reads.
    pub files: Vec<(PathBuf, usize)>,
}

/// Parse one sllurp CSV export from bytes, appending to `log`; returns the
/// number of reads added.
pub fn parse_impinj_into(
    bytes: &[u8],
    name: &str,
    opts: &ImpinjOptions,
    log: &mut ReadLog,
) -> Result<usize, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_time = t.require("timestamp")?;
    let c_epc = t.require("epc")?;
    let c_ant = t.find("antenna");
    let c_rssi = t.find("rssi");
    let c_phase = t.find("phase_angle");
    let c_chan = t.find("channel_index");
    let before = log.reads.len();
    while t.next_row()? {
        let ts = t.cell(c_time);
        let time_s = match ts.parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => parse_iso8601(ts).ok_or_else(|| {
                t.bad(c_time, format!("'{ts}' is neither epoch seconds nor an ISO 8601 time"), "write seconds since 1970 such as 1746737577.72374, or a time such as 2025-04-28T17:50:55.460336")
            })?,
        };
        let time_s = t.in_range(c_time, time_s, &ranges::TIME_S)?;
        let mut read = Read::new(time_s, TagId(0));
        read.antenna = t.u32_pos_opt(c_ant)?.unwrap_or(1);
        read.rssi_dbm = t.f64_opt_in(c_rssi, &ranges::RSSI_DBM)?;
        if let Some(raw) = t.f64_opt(c_phase)? {
            if !(0.0..4096.0).contains(&raw) {
                return Err(t.bad(
                    c_phase.unwrap_or(0),
                    format!("raw phase {raw} is outside 0..4095"),
                    "Impinj reports phase as a 12-bit value 0..4095",
                ));
            }
            read.phase_rad = Some(raw * std::f64::consts::TAU / 4096.0);
        }
        if let (Some(ch), Some(i)) = (t.u32_pos_opt(c_chan)?, c_chan) {
            if ch > opts.channels {
                return Err(t.bad(
                    i,
                    format!(
                        "channel index {ch} of {}: the hop table has channels 1..{}",
                        opts.channels, opts.channels
                    ),
                    "check the export's region (FCC has 50 channels), or give the reader's table with --channels, --first-channel-hz and --channel-step-hz",
                ));
            }
            let f = t.in_range(i, opts.frequency_hz(ch), &ranges::FREQUENCY_HZ)?;
            read.frequency_hz = Some(f);
        }
        let cell = t.cell(c_epc);
        let hex = cell
            .strip_prefix("b'")
            .and_then(|s| s.strip_suffix('\''))
            .or_else(|| cell.strip_prefix("b\"").and_then(|s| s.strip_suffix('"')))
            .unwrap_or(cell);
        let epc = t.epc_str(c_epc, hex)?;
        log.push(&epc, read);
    }
    Ok(log.reads.len() - before)
}

/// Import one sllurp CSV file.
pub fn import_impinj_file(
    path: impl AsRef<Path>,
    opts: &ImpinjOptions,
) -> Result<ImpinjImport, IoError> {
    let path = path.as_ref();
    let mut log = ReadLog::new();
    let n = parse_impinj_into(
        &read_input(path)?,
        &path.display().to_string(),
        opts,
        &mut log,
    )?;
    Ok(finish(log, vec![(path.to_path_buf(), n)]))
}

/// Import every `*.csv` file of `dir`, sorted by file name, concatenated.
pub fn import_impinj_dir(
    dir: impl AsRef<Path>,
    opts: &ImpinjOptions,
) -> Result<ImpinjImport, IoError> {
    let dir = dir.as_ref();
    let shown = dir.display().to_string();
    let mut paths: Vec<PathBuf> = crate::input::list_dir(dir)?
        .into_iter()
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("csv")))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(IoError::Bad {
            file: shown,
            line: 1,
            col: 1,
            column: None,
            message: "the folder holds no .csv files".into(),
            hint: Some("point at the folder that holds the sllurp CSV exports".into()),
        });
    }
    let mut log = ReadLog::new();
    let mut files = Vec::with_capacity(paths.len());
    for p in paths {
        let n = parse_impinj_into(&read_input(&p)?, &p.display().to_string(), opts, &mut log)?;
        files.push((p, n));
    }
    Ok(finish(log, files))
}

fn finish(log: ReadLog, files: Vec<(PathBuf, usize)>) -> ImpinjImport {
    let ports: BTreeSet<u32> = log.reads.iter().map(|r| r.antenna).collect();
    let mut antennas: Vec<Antenna> = ports
        .into_iter()
        .map(|port| Antenna {
            port,
            ..Antenna::default()
        })
        .collect();
    if antennas.is_empty() {
        antennas.push(Antenna::default());
    }
    let device = Device {
        reader: ReaderConfig {
            phase_period_rad: std::f64::consts::TAU,
            phase_sign: PhaseSign::Positive,
            ..ReaderConfig::default()
        },
        antennas,
    };
    ImpinjImport { log, device, files }
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Seconds since the Unix epoch of an ISO 8601 time `YYYY-MM-DD[T ]hh:mm:ss[.frac][Z|±hh:mm]`
/// (UTC when no zone is given).
pub fn parse_iso8601(s: &str) -> Option<f64> {
    let s = s.trim();
    let b = s.as_bytes();
    if b.len() < 19
        || b[4] != b'-'
        || b[7] != b'-'
        || !(b[10] == b'T' || b[10] == b' ' || b[10] == b't')
        || b[13] != b':'
        || b[16] != b':'
    {
        return None;
    }
    let num = |r: std::ops::Range<usize>| -> Option<i64> {
        let p = s.get(r)?;
        if p.bytes().all(|c| c.is_ascii_digit()) {
            p.parse().ok()
        } else {
            None
        }
    };
    let (y, mo, d) = (num(0..4)?, num(5..7)?, num(8..10)?);
    let (h, mi, sec) = (num(11..13)?, num(14..16)?, num(17..19)?);
    if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || h > 23 || mi > 59 || sec > 60 {
        return None;
    }
    let mut rest = &s[19..];
    let mut frac = 0.0;
    if let Some(r) = rest.strip_prefix('.').or_else(|| rest.strip_prefix(',')) {
        let n = r.bytes().take_while(u8::is_ascii_digit).count();
        if n == 0 {
            return None;
        }
        frac = format!("0.{}", &r[..n]).parse().ok()?;
        rest = &r[n..];
    }
    let offset_s = match rest {
        "" | "Z" | "z" => 0,
        _ => {
            let sign = match rest.as_bytes()[0] {
                b'+' => 1,
                b'-' => -1,
                _ => return None,
            };
            let z = rest[1..].replace(':', "");
            if z.len() != 4 || !z.bytes().all(|c| c.is_ascii_digit()) {
                return None;
            }
            let hh: i64 = z[..2].parse().ok()?;
            let mm: i64 = z[2..].parse().ok()?;
            sign * (hh * 3600 + mm * 60)
        }
    };
    let days = days_from_civil(y, mo, d);
    let whole = days * 86_400 + h * 3600 + mi * 60 + sec - offset_s;
    Some(whole as f64 + frac)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn iso_times() {
        assert_eq!(parse_iso8601("1970-01-01T00:00:00"), Some(0.0));
        // date -u -d 2025-04-28T17:50:55 +%s = 1745862655
        assert_eq!(parse_iso8601("2025-04-28T17:50:55"), Some(1_745_862_655.0));
        let t = parse_iso8601("2025-04-28 17:50:55.460336").unwrap();
        assert!((t - 1_745_862_655.460336).abs() < 1e-6);
        assert_eq!(
            parse_iso8601("2025-04-28T19:50:55+02:00"),
            Some(1_745_862_655.0)
        );
        assert_eq!(parse_iso8601("2000-02-29T00:00:00Z"), Some(951_782_400.0));
        assert_eq!(parse_iso8601("2025-13-01T00:00:00"), None);
        assert_eq!(parse_iso8601("garbage"), None);
    }

    #[test]
    fn fcc_table() {
        let o = ImpinjOptions::default();
        assert_eq!(o.frequency_hz(1), 902.75e6);
        assert_eq!(o.frequency_hz(50), 927.25e6);
    }

    #[test]
    fn bytes_literal_epc() {
        let csv = b"timestamp,reader,antenna,rssi,epc,phase_angle,channel_index,doppler_frequency\n1746737577.72374,192.168.0.219:5084,1,-39,b'303435fc8803d056d15b963f',1024,7,332\n";
        let mut log = ReadLog::new();
        parse_impinj_into(csv, "x.csv", &ImpinjOptions::default(), &mut log).unwrap();
        assert_eq!(log.epcs[0].to_string(), "303435fc8803d056d15b963f");
        let r = &log.reads[0];
        assert!((r.phase_rad.unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(r.frequency_hz, Some(905.75e6));
    }
}
