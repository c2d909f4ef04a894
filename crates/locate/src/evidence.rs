//! The evidence every estimator reads: a scan (log, device, trajectory, the
//! reads placed in the world, the inventory rounds) and, per tag, its reads
//! with the antenna pose at each. Non-reads live in the round table
//! ([`ScanEvidence::rounds`]): every round queried every tag in the field,
//! so a round without a tag's reply is evidence too.
//!
//! One scan is built once and shared by every method that runs on it; the
//! per-tag index and the round table are built on first use, and their
//! build times kept ([`ScanEvidence::stage_times`]). The per-tag index holds
//! read indices only (4 bytes a placed read); a tag's [`TagEvidence`] is
//! assembled when it is localized ([`ScanEvidence::tag`]) and dropped after,
//! so a scan of a million reads never holds a second copy of them.
//!
//! A scan can be limited to some of its tags ([`ScanEvidence::with_tags`],
//! e.g. an EPC shard): only those are localized, while the rounds still
//! come from every tag's reads, so each selected tag sees exactly the
//! evidence it sees in the whole scan.

use std::sync::OnceLock;
use std::time::Instant;

use nalgebra::Isometry3;
use tagtwin_core::{
    AlignOptions, Alignment, Device, Epc, Flag, Read, ReadLog, TagEstimate, TagId, Trajectory,
};

use crate::rounds::{RoundSource, RoundTable, round_table};

/// The reads of one tag, each with the antenna pose `T_WA` at the read.
pub struct TagEvidence<'a> {
    /// The tag's id in the log.
    pub id: TagId,
    /// The tag.
    pub epc: &'a Epc,
    /// Its reads that could be placed in the world, in log order.
    pub reads: Vec<(&'a Read, Isometry3<f64>)>,
}

/// The placed reads grouped per tag, as indices (a CSR layout): tag `i`'s
/// reads are `alignment.reads[order[start[i]..start[i + 1]]]`, in log order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TagIndex {
    /// Per tag, where its reads start in `order`; one more entry at the end.
    pub start: Vec<u32>,
    /// Indices into [`Alignment::reads`], grouped by tag.
    pub order: Vec<u32>,
}

impl TagIndex {
    /// Group the placed reads of `alignment` by tag (a counting sort: two
    /// passes, no per-tag allocation).
    pub fn build(log: &ReadLog, alignment: &Alignment) -> Self {
        let n_tags = log.epcs.len();
        let mut start = vec![0u32; n_tags + 1];
        let tag_of = |a: &tagtwin_core::AlignedRead| {
            log.reads
                .get(a.read)
                .map(|r| r.tag.0 as usize)
                .filter(|&t| t < n_tags)
        };
        for a in &alignment.reads {
            if let Some(t) = tag_of(a) {
                start[t + 1] += 1;
            }
        }
        for i in 0..n_tags {
            start[i + 1] += start[i];
        }
        let mut next = start.clone();
        let mut order = vec![0u32; start[n_tags] as usize];
        for (j, a) in alignment.reads.iter().enumerate() {
            if let Some(t) = tag_of(a) {
                order[next[t] as usize] = j as u32;
                next[t] += 1;
            }
        }
        TagIndex { start, order }
    }

    /// Indices into [`Alignment::reads`] of tag `i`'s placed reads.
    pub fn of(&self, i: usize) -> &[u32] {
        match (self.start.get(i), self.start.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.order[a as usize..b as usize],
            _ => &[],
        }
    }
}

/// How long building the scan's shared evidence took, seconds of wall time
/// (0 for a part not built).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EvidenceTimes {
    /// Grouping the placed reads per tag.
    pub group_s: f64,
    /// The round table.
    pub rounds_s: f64,
}

/// One scan's evidence: what the estimators of every tag share.
pub struct ScanEvidence<'a> {
    /// The reader log.
    pub log: &'a ReadLog,
    /// The device trajectory, when the reads do not carry their antenna
    /// positions.
    pub trajectory: Option<&'a Trajectory>,
    /// The device: reader, antennas.
    pub device: &'a Device,
    /// The reads placed in the world.
    pub alignment: &'a Alignment,
    /// The options the reads were placed with (the rounds use the same).
    pub align: AlignOptions,
    /// Where the inventory rounds come from.
    pub round_source: RoundSource,
    /// The tags to localize, ascending ids; `None`: every tag.
    selected: Option<Vec<usize>>,
    index: OnceLock<(TagIndex, f64)>,
    tags: OnceLock<Vec<TagEvidence<'a>>>,
    rounds: OnceLock<(RoundTable, f64)>,
}

impl<'a> ScanEvidence<'a> {
    /// A scan from its parts; rounds from the `round` column (time bins of
    /// 0.1 s without one).
    pub fn new(
        log: &'a ReadLog,
        trajectory: Option<&'a Trajectory>,
        device: &'a Device,
        alignment: &'a Alignment,
    ) -> Self {
        ScanEvidence {
            log,
            trajectory,
            device,
            alignment,
            align: AlignOptions::default(),
            round_source: RoundSource::default(),
            selected: None,
            index: OnceLock::new(),
            tags: OnceLock::new(),
            rounds: OnceLock::new(),
        }
    }

    /// The same scan with rounds found another way.
    #[must_use]
    pub fn with_round_source(mut self, source: RoundSource) -> Self {
        self.round_source = source;
        self.rounds = OnceLock::new();
        self
    }

    /// The same scan with the options the reads were aligned with.
    #[must_use]
    pub fn with_align_options(mut self, align: AlignOptions) -> Self {
        self.align = align;
        self.rounds = OnceLock::new();
        self
    }

    /// The same scan localizing only the tags whose EPC passes `keep` (an
    /// EPC shard: `|e| shard.contains(e)`). Everything scan-level (the
    /// rounds, the non-reads) still comes from every tag's reads.
    #[must_use]
    pub fn with_tags(mut self, keep: impl Fn(&Epc) -> bool) -> Self {
        self.selected = Some(
            (0..self.log.epcs.len())
                .filter(|&i| keep(&self.log.epcs[i]))
                .collect(),
        );
        self
    }

    /// The per-tag index of the placed reads.
    pub fn index(&self) -> &TagIndex {
        &self
            .index
            .get_or_init(|| {
                let t0 = Instant::now();
                let ix = TagIndex::build(self.log, self.alignment);
                (ix, t0.elapsed().as_secs_f64())
            })
            .0
    }

    /// Tag `i`'s evidence (its placed reads with their poses), assembled now;
    /// an id past the log's tags gives an empty one.
    pub fn tag(&self, i: usize) -> TagEvidence<'a> {
        let log: &'a ReadLog = self.log;
        let alignment: &'a Alignment = self.alignment;
        let reads = self
            .index()
            .of(i)
            .iter()
            .filter_map(|&j| {
                let a = alignment.reads.get(j as usize)?;
                Some((log.reads.get(a.read)?, a.world_from_antenna))
            })
            .collect();
        TagEvidence {
            id: TagId(i as u32),
            epc: log.epcs.get(i).unwrap_or(&EMPTY_EPC),
            reads,
        }
    }

    /// Tag `i`'s placed reads, without assembling its evidence.
    pub fn reads_of(&self, i: usize) -> impl Iterator<Item = &'a Read> + '_ {
        let log: &'a ReadLog = self.log;
        let alignment: &'a Alignment = self.alignment;
        self.index().of(i).iter().filter_map(move |&j| {
            alignment
                .reads
                .get(j as usize)
                .and_then(|a| log.reads.get(a.read))
        })
    }

    /// Per tag (index = tag id), its placed reads; tags with no placed read
    /// have an empty list. This holds every placed read a second time (a
    /// reference and a pose each): for every tag at once use
    /// [`ScanEvidence::selected`] and [`ScanEvidence::tag`] instead.
    pub fn tags(&self) -> &[TagEvidence<'a>] {
        self.tags
            .get_or_init(|| (0..self.n_tags()).map(|i| self.tag(i)).collect())
    }

    /// The inventory rounds (reads and non-reads), placed in the world.
    pub fn rounds(&self) -> &RoundTable {
        &self
            .rounds
            .get_or_init(|| {
                let t0 = Instant::now();
                let table = round_table(
                    self.log,
                    self.trajectory,
                    self.device,
                    self.round_source,
                    &self.align,
                );
                (table, t0.elapsed().as_secs_f64())
            })
            .0
    }

    /// Number of tags in the log.
    pub fn n_tags(&self) -> usize {
        self.log.epcs.len()
    }

    /// The ids of the tags to localize, ascending: every tag, or those of
    /// [`ScanEvidence::with_tags`].
    pub fn selected(&self) -> std::borrow::Cow<'_, [usize]> {
        match &self.selected {
            Some(v) => std::borrow::Cow::Borrowed(v),
            None => std::borrow::Cow::Owned((0..self.n_tags()).collect()),
        }
    }

    /// Number of tags to localize.
    pub fn n_selected(&self) -> usize {
        self.selected.as_ref().map_or(self.n_tags(), Vec::len)
    }

    /// Whether tag `i` is to be localized.
    pub fn is_selected(&self, i: usize) -> bool {
        match &self.selected {
            Some(v) => v.binary_search(&i).is_ok(),
            None => i < self.n_tags(),
        }
    }

    /// Whether only some of the tags are localized.
    pub fn is_partial(&self) -> bool {
        self.selected.is_some()
    }

    /// A row per tag of the log (index = tag id) from `rows`, the rows of
    /// the selected tags in order; the other tags get a row without a
    /// position (what code that indexes rows by tag id needs).
    pub fn rows_by_id(&self, rows: &[TagEstimate]) -> Vec<TagEstimate> {
        let mut all: Vec<TagEstimate> = self
            .log
            .epcs
            .iter()
            .map(|e| TagEstimate::unlocalized(e.clone(), 0, "", Flag::NoReads))
            .collect();
        for (&i, r) in self.selected().iter().zip(rows) {
            if let Some(slot) = all.get_mut(i) {
                *slot = r.clone();
            }
        }
        all
    }

    /// How long the per-tag index and the round table took to build (0 for
    /// one not built).
    pub fn stage_times(&self) -> EvidenceTimes {
        EvidenceTimes {
            group_s: self.index.get().map_or(0.0, |x| x.1),
            rounds_s: self.rounds.get().map_or(0.0, |x| x.1),
        }
    }
}

/// The EPC of a tag id past the log's table (never localized).
static EMPTY_EPC: std::sync::LazyLock<Epc> = std::sync::LazyLock::new(|| Epc::from_bytes(&[]));

/// Group aligned reads by tag, in tag-id order (tags with no placed read
/// get an empty list).
pub fn group_by_tag<'a>(log: &'a ReadLog, alignment: &Alignment) -> Vec<TagEvidence<'a>> {
    let mut groups: Vec<TagEvidence<'a>> = log
        .epcs
        .iter()
        .enumerate()
        .map(|(i, epc)| TagEvidence {
            id: TagId(i as u32),
            epc,
            reads: Vec::new(),
        })
        .collect();
    for a in &alignment.reads {
        let r = &log.reads[a.read];
        let TagId(id) = r.tag;
        if let Some(g) = groups.get_mut(id as usize) {
            g.reads.push((r, a.world_from_antenna));
        }
    }
    groups
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use tagtwin_core::AlignedRead;

    use super::*;

    /// A log of `n` reads over 7 tags in a scrambled order, every third
    /// read not placed.
    fn scan_parts(n: usize) -> (ReadLog, Alignment) {
        let mut log = ReadLog::new();
        for i in 0..n {
            let epc: Epc = format!("30{:02x}", (i * 5 + i / 3) % 7).parse().unwrap();
            log.push(&epc, Read::new(i as f64, TagId(0)));
        }
        let reads = (0..n)
            .filter(|i| i % 3 != 1)
            .map(|i| AlignedRead {
                read: i,
                world_from_antenna: Isometry3::translation(i as f64, 0.5, -(i as f64)),
            })
            .collect();
        let alignment = Alignment {
            reads,
            ..Alignment::default()
        };
        (log, alignment)
    }

    #[test]
    fn the_index_groups_as_group_by_tag_does() {
        let (log, alignment) = scan_parts(400);
        let device = Device::default();
        let scan = ScanEvidence::new(&log, None, &device, &alignment);
        let old = group_by_tag(&log, &alignment);
        assert_eq!(old.len(), scan.n_tags());
        for (i, g) in old.iter().enumerate() {
            let t = scan.tag(i);
            assert_eq!(t.id, g.id);
            assert_eq!(t.epc, g.epc);
            assert_eq!(t.reads.len(), g.reads.len());
            for ((ra, pa), (rb, pb)) in t.reads.iter().zip(&g.reads) {
                assert!(std::ptr::eq(*ra, *rb), "the same read, by reference");
                assert_eq!(pa, pb);
            }
            assert_eq!(scan.reads_of(i).count(), g.reads.len());
        }
        assert_eq!(scan.tags().len(), old.len());
        // Past the table: empty.
        assert!(scan.tag(99).reads.is_empty());
        assert_eq!(scan.index().order.len(), alignment.reads.len());
        assert!(scan.stage_times().group_s >= 0.0);
    }

    #[test]
    fn a_selection_limits_the_tags_and_keeps_ids() {
        let (log, alignment) = scan_parts(100);
        let device = Device::default();
        let keep: Vec<Epc> = vec![log.epcs[1].clone(), log.epcs[4].clone()];
        let scan =
            ScanEvidence::new(&log, None, &device, &alignment).with_tags(|e| keep.contains(e));
        assert!(scan.is_partial());
        assert_eq!(&*scan.selected(), &[1, 4]);
        assert_eq!(scan.n_selected(), 2);
        assert!(scan.is_selected(4) && !scan.is_selected(0));
        let rows: Vec<TagEstimate> = [1usize, 4]
            .iter()
            .map(|&i| TagEstimate::unlocalized(log.epcs[i].clone(), i, "m", Flag::NoPhase))
            .collect();
        let all = scan.rows_by_id(&rows);
        assert_eq!(all.len(), log.epcs.len());
        assert_eq!(all[4], rows[1]);
        assert_eq!(all[0].epc, log.epcs[0]);
        assert_eq!(all[0].flags, vec![Flag::NoReads]);
        let whole = ScanEvidence::new(&log, None, &device, &alignment);
        assert!(!whole.is_partial());
        assert_eq!(whole.selected().len(), log.epcs.len());
    }
}
