//! `tagtwin inspect BAG`: the container, every topic with its type, message
//! count and time span, the TF tree, and where a file cut short stops.

use std::collections::BTreeMap;

use crate::bag::{Bag, Container, Cut};
use crate::error::BagError;
use crate::known::{self, stamp_text};
use crate::tf::TfTree;

/// One topic's summary.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicSummary {
    /// Topic.
    pub topic: String,
    /// Type.
    pub type_name: String,
    /// Messages.
    pub count: u64,
    /// First and last log time, ns.
    pub span_ns: Option<(u64, u64)>,
    /// Whether a definition came with it.
    pub has_definition: bool,
}

/// What is in a log.
#[derive(Clone, Debug)]
pub struct Inspection {
    /// Container kind.
    pub container: Container,
    /// Bytes read.
    pub bytes: u64,
    /// Topics in name order.
    pub topics: Vec<TopicSummary>,
    /// The TF tree of `/tf` and `/tf_static`.
    pub tf: TfTree,
    /// Where the file was cut short.
    pub cut: Option<Cut>,
}

/// Scan `bag` and summarize it.
pub fn inspect(bag: &Bag) -> Result<Inspection, BagError> {
    let mut stats: Vec<(u64, Option<(u64, u64)>)> = Vec::new();
    let mut tf = TfTree::default();
    let file = bag.path.display().to_string();
    let end = bag.scan(&mut |ci, c, t, data| {
        if stats.len() <= ci {
            stats.resize(ci + 1, (0, None));
        }
        let s = &mut stats[ci];
        s.0 += 1;
        s.1 = Some(match s.1 {
            Some((a, b)) => (a.min(t), b.max(t)),
            None => (t, t),
        });
        if matches!(c.topic.as_str(), "/tf" | "/tf_static" | "tf")
            && known::is_tf_message(&c.type_name)
        {
            let links = known::decode_tf(data, c.encoding).map_err(|e| BagError::Decode {
                file: file.clone(),
                topic: c.topic.clone(),
                type_name: c.type_name.clone(),
                index: s.0 - 1,
                message: e.to_string(),
            })?;
            for l in links {
                tf.add(l, c.topic == "/tf_static");
            }
        }
        Ok(())
    })?;
    tf.finish();
    let mut by_topic: BTreeMap<String, TopicSummary> = BTreeMap::new();
    for (i, c) in end.connections.iter().enumerate() {
        let (n, span) = stats.get(i).copied().unwrap_or((0, None));
        let e = by_topic.entry(c.topic.clone()).or_insert(TopicSummary {
            topic: c.topic.clone(),
            type_name: c.type_name.clone(),
            count: 0,
            span_ns: None,
            has_definition: c.definition.is_some(),
        });
        e.count += n;
        e.span_ns = match (e.span_ns, span) {
            (Some((a, b)), Some((c, d))) => Some((a.min(c), b.max(d))),
            (x, y) => x.or(y),
        };
    }
    Ok(Inspection {
        container: bag.container,
        bytes: end.bytes,
        topics: by_topic.into_values().collect(),
        tf,
        cut: end.cut,
    })
}

impl Inspection {
    /// As a text table.
    pub fn table(&self) -> String {
        let mut s = format!("{}, {} bytes\n", self.container, self.bytes);
        let w = self
            .topics
            .iter()
            .map(|t| t.topic.len())
            .max()
            .unwrap_or(5)
            .max(5);
        let tw = self
            .topics
            .iter()
            .map(|t| t.type_name.len())
            .max()
            .unwrap_or(4)
            .max(4);
        s += &format!(
            "{:<w$}  {:<tw$}  {:>9}  {:>21}  {:>21}  {:>9}\n",
            "topic", "type", "messages", "first (log time, s)", "last", "span s"
        );
        for t in &self.topics {
            let (a, b, d) = match t.span_ns {
                Some((a, b)) => (
                    stamp_text(a as i64),
                    stamp_text(b as i64),
                    format!("{:.3}", (b - a) as f64 * 1e-9),
                ),
                None => ("-".into(), "-".into(), "-".into()),
            };
            s += &format!(
                "{:<w$}  {:<tw$}  {:>9}  {:>21}  {:>21}  {:>9}\n",
                t.topic, t.type_name, t.count, a, b, d
            );
        }
        s += "TF tree:\n";
        s += &self.tf.describe();
        if let Some(c) = &self.cut {
            s += &format!(
                "warning: the file is cut short at byte {}: {}; everything above was read before it\n",
                c.offset, c.what
            );
        }
        s
    }
}
