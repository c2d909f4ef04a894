//! The evidence every estimator reads: a scan (log, device, trajectory, the
//! reads placed in the world, the inventory rounds) and, per tag, its reads
//! with the antenna pose at each. Non-reads live in the round table
//! ([`ScanEvidence::rounds`]): every round queried every tag in the field,
//! so a round without a tag's reply is evidence too.
//!
//! One scan is built once and shared by every method that runs on it; the
//! per-tag groups and the round table are built on first use.

use std::sync::OnceLock;

use nalgebra::Isometry3;
use tagtwin_core::{AlignOptions, Alignment, Device, Epc, Read, ReadLog, TagId, Trajectory};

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
    tags: OnceLock<Vec<TagEvidence<'a>>>,
    rounds: OnceLock<RoundTable>,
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

    /// Per tag (index = tag id), its placed reads; tags with no placed read
    /// have an empty list.
    pub fn tags(&self) -> &[TagEvidence<'a>] {
        self.tags
            .get_or_init(|| group_by_tag(self.log, self.alignment))
    }

    /// The inventory rounds (reads and non-reads), placed in the world.
    pub fn rounds(&self) -> &RoundTable {
        self.rounds.get_or_init(|| {
            round_table(
                self.log,
                self.trajectory,
                self.device,
                self.round_source,
                &self.align,
            )
        })
    }

    /// Number of tags in the log.
    pub fn n_tags(&self) -> usize {
        self.log.epcs.len()
    }
}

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
