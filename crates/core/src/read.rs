//! Reader logs: one [`Read`] per tag report, EPCs interned in a [`ReadLog`].

use std::collections::HashMap;

use crate::epc::Epc;

/// Index of a tag in a [`ReadLog`]'s EPC table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TagId(pub u32);

/// One tag report. Optional fields are `None` when the log does not carry
/// them (an empty cell in reads.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct Read {
    /// Read time, seconds, on the reader's clock (the device's
    /// `time_offset_s` takes it to the trajectory clock).
    pub time_s: f64,
    /// The tag, an index into [`ReadLog::epcs`].
    pub tag: TagId,
    /// Antenna port (1 when the log does not say).
    pub antenna: u32,
    /// Received signal strength, dBm.
    pub rssi_dbm: Option<f64>,
    /// Reported phase, radians, wrapped to the reader's phase period.
    pub phase_rad: Option<f64>,
    /// Carrier frequency of this read, Hz.
    pub frequency_hz: Option<f64>,
    /// Reader transmit power for this read, dBm.
    pub tx_power_dbm: Option<f64>,
    /// Inventory round index.
    pub round: Option<u64>,
    /// Pan of an actuated antenna, radians.
    pub pan_rad: Option<f64>,
    /// Tilt of an actuated antenna, radians.
    pub tilt_rad: Option<f64>,
    /// Antenna phase centre in `W` at the read, when the log records it.
    pub antenna_in_world: Option<[f64; 3]>,
}

impl Read {
    /// A read with only the required fields set (antenna port 1).
    pub fn new(time_s: f64, tag: TagId) -> Self {
        Read {
            time_s,
            tag,
            antenna: 1,
            rssi_dbm: None,
            phase_rad: None,
            frequency_hz: None,
            tx_power_dbm: None,
            round: None,
            pan_rad: None,
            tilt_rad: None,
            antenna_in_world: None,
        }
    }
}

/// A reader log: the reads and the table of EPCs they refer to.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadLog {
    /// Distinct EPCs, in order of first appearance.
    pub epcs: Vec<Epc>,
    /// The reads, in file order.
    pub reads: Vec<Read>,
    index: HashMap<Epc, TagId>,
}

impl ReadLog {
    /// An empty log.
    pub fn new() -> Self {
        Self::default()
    }

    /// The id of `epc`, adding it to the table if new.
    pub fn intern(&mut self, epc: &Epc) -> TagId {
        if let Some(id) = self.index.get(epc) {
            return *id;
        }
        let id = TagId(self.epcs.len() as u32);
        self.epcs.push(epc.clone());
        self.index.insert(epc.clone(), id);
        id
    }

    /// The id of `epc`, if the log has it.
    pub fn id_of(&self, epc: &Epc) -> Option<TagId> {
        self.index.get(epc).copied()
    }

    /// The EPC of a tag id.
    pub fn epc(&self, id: TagId) -> &Epc {
        &self.epcs[id.0 as usize]
    }

    /// Append a read of `epc`.
    pub fn push(&mut self, epc: &Epc, mut read: Read) {
        read.tag = self.intern(epc);
        self.reads.push(read);
    }

    /// Number of reads of each tag, indexed by `TagId`.
    pub fn reads_per_tag(&self) -> Vec<usize> {
        let mut n = vec![0usize; self.epcs.len()];
        for r in &self.reads {
            n[r.tag.0 as usize] += 1;
        }
        n
    }

    /// Sort reads by time (stable: equal times keep file order).
    pub fn sort_by_time(&mut self) {
        self.reads.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    }

    /// Put the log in its canonical order, so that whatever depends on the
    /// order of the rows (tag ids, and with them a seeded estimator's
    /// random stream and the order of output rows) is a function of the set
    /// of reads: reads sorted by (time, antenna, EPC, then every other
    /// field), EPCs renumbered by first appearance in that order. A log
    /// whose row order carries meaning (none of tagtwin's) must not be
    /// canonicalized.
    pub fn canonicalize(&mut self) {
        let opt = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => a.total_cmp(&b),
            (a, b) => a.is_some().cmp(&b.is_some()),
        };
        let epcs = std::mem::take(&mut self.epcs);
        let mut reads = std::mem::take(&mut self.reads);
        reads.sort_by(|a, b| {
            a.time_s
                .total_cmp(&b.time_s)
                .then(a.antenna.cmp(&b.antenna))
                .then_with(|| epcs[a.tag.0 as usize].cmp(&epcs[b.tag.0 as usize]))
                .then_with(|| opt(a.rssi_dbm, b.rssi_dbm))
                .then_with(|| opt(a.phase_rad, b.phase_rad))
                .then_with(|| opt(a.frequency_hz, b.frequency_hz))
                .then_with(|| opt(a.tx_power_dbm, b.tx_power_dbm))
                .then(a.round.cmp(&b.round))
                .then_with(|| opt(a.pan_rad, b.pan_rad))
                .then_with(|| opt(a.tilt_rad, b.tilt_rad))
                .then_with(|| {
                    let p = |r: &Read| r.antenna_in_world.unwrap_or([f64::NAN; 3]);
                    let (pa, pb) = (p(a), p(b));
                    (0..3)
                        .map(|k| pa[k].total_cmp(&pb[k]))
                        .find(|o| o.is_ne())
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
        });
        self.index.clear();
        for mut r in reads {
            let epc = &epcs[r.tag.0 as usize];
            r.tag = self.intern(epc);
            self.reads.push(r);
        }
    }

    /// The time span `(first, last)` of the reads, or `None` when empty.
    pub fn time_span(&self) -> Option<(f64, f64)> {
        let mut it = self.reads.iter().map(|r| r.time_s);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), t| (lo.min(t), hi.max(t))))
    }
}

/// One camera image of a frames folder (frames.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Capture time, seconds, on the trajectory clock.
    pub time_s: f64,
    /// Image file, relative to the frames folder.
    pub file: String,
    /// Registered 16-bit depth image (millimetres), relative to the folder.
    pub depth_file: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interning() {
        let mut log = ReadLog::new();
        let a: Epc = "aa".parse().unwrap();
        let b: Epc = "bb".parse().unwrap();
        log.push(&a, Read::new(2.0, TagId(0)));
        log.push(&b, Read::new(1.0, TagId(0)));
        log.push(&a, Read::new(3.0, TagId(0)));
        assert_eq!(log.epcs.len(), 2);
        assert_eq!(log.reads_per_tag(), vec![2, 1]);
        assert_eq!(log.id_of(&b), Some(TagId(1)));
        assert_eq!(log.time_span(), Some((1.0, 3.0)));
        log.sort_by_time();
        assert_eq!(log.reads[0].tag, TagId(1));
    }

    #[test]
    fn canonical_order_is_a_function_of_the_set() {
        let epcs: Vec<Epc> = ["aa", "bb", "cc"]
            .iter()
            .map(|e| e.parse().unwrap())
            .collect();
        let rows = [
            (1.0, 0, 1, -60.0),
            (1.0, 1, 1, -61.0),
            (0.5, 2, 2, -59.0),
            (1.0, 0, 1, -58.0),
        ];
        let log_of = |order: &[usize]| {
            let mut log = ReadLog::new();
            for &i in order {
                let (t, e, ant, rssi) = rows[i];
                let mut r = Read::new(t, TagId(0));
                r.antenna = ant;
                r.rssi_dbm = Some(rssi);
                log.push(&epcs[e], r);
            }
            log.canonicalize();
            log
        };
        let a = log_of(&[0, 1, 2, 3]);
        assert_eq!(a, log_of(&[3, 2, 1, 0]));
        assert_eq!(a, log_of(&[1, 3, 0, 2]));
        assert_eq!(a.epc(a.reads[0].tag), &epcs[2]);
        assert_eq!(a.reads[1].rssi_dbm, Some(-60.0));
    }
}
