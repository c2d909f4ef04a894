//! TF trees from `/tf` and `/tf_static`, and chains through them, as tf2
//! computes `lookupTransform(parent, child, t)`: the path between the two
//! frames through their common ancestor (each link followed forward, or
//! inverted when walked from child to parent), static links constant,
//! dynamic links interpolated at `t` between their neighbouring stamps
//! (linear in position, slerp in rotation: tf2's `BufferCore`), and `t`
//! outside a dynamic link's stamps not answered (tf2's extrapolation error).

use std::collections::{BTreeMap, HashMap, VecDeque};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use tagtwin_core::trajectory::interpolate_pose;

use crate::known::{Pose7, StampNs, TfLink, stamp_text};

/// A pose as an isometry (the quaternion normalised).
pub fn iso(p: &Pose7) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(p[6], p[3], p[4], p[5])),
    )
}

/// One link of the tree.
#[derive(Clone, Debug, Default)]
pub struct Link {
    /// Static (`/tf_static`): its latest transform and stamp.
    pub fixed: Option<(StampNs, Pose7)>,
    /// Dynamic (`/tf`): stamped transforms, sorted, one per stamp.
    pub samples: Vec<(StampNs, Pose7)>,
}

impl Link {
    /// Whether the link is dynamic.
    pub fn is_dynamic(&self) -> bool {
        !self.samples.is_empty()
    }

    /// The transform at `t` (static: always; dynamic: interpolated inside
    /// its span, `None` outside).
    pub fn at(&self, t: StampNs) -> Option<Isometry3<f64>> {
        if !self.is_dynamic() {
            return self.fixed.map(|f| iso(&f.1));
        }
        let s = &self.samples;
        let i = s.partition_point(|x| x.0 < t);
        if i < s.len() && s[i].0 == t {
            return Some(iso(&s[i].1));
        }
        if i == 0 || i == s.len() {
            return None;
        }
        let (t0, a) = (&s[i - 1].0, &s[i - 1].1);
        let (t1, b) = (&s[i].0, &s[i].1);
        let u = (t - t0) as f64 / (t1 - t0) as f64;
        Some(interpolate_pose(&iso(a), &iso(b), u))
    }
}

/// The TF tree of a log: links keyed by (parent, child).
#[derive(Clone, Debug, Default)]
pub struct TfTree {
    /// The links.
    pub links: BTreeMap<(String, String), Link>,
}

/// The frames of a chain, from its start to its end: each step a link and
/// whether it is walked forward (parent to child).
pub type Path = Vec<((String, String), bool)>;

/// A chain composed at the stamps of its most frequent dynamic link.
#[derive(Clone, Debug)]
pub struct Chain {
    /// The path.
    pub path: Path,
    /// The dynamic link whose stamps were used, if the chain has one.
    pub driver: Option<(String, String)>,
    /// Stamps and `T_parent_child` at them.
    pub poses: Vec<(StampNs, Isometry3<f64>)>,
    /// Driver stamps skipped: outside another dynamic link's span.
    pub skipped: usize,
}

impl TfTree {
    /// Add a link from `/tf` (`fixed = false`) or `/tf_static`.
    pub fn add(&mut self, l: TfLink, fixed: bool) {
        let e = self.links.entry((l.parent, l.child)).or_default();
        if fixed {
            e.fixed = Some((l.stamp_ns, l.transform));
        } else {
            e.samples.push((l.stamp_ns, l.transform));
        }
    }

    /// Sort every dynamic link's samples (a stamp twice keeps the last).
    pub fn finish(&mut self) {
        for l in self.links.values_mut() {
            l.samples.sort_by_key(|s| s.0);
            let mut out: Vec<(StampNs, Pose7)> = Vec::with_capacity(l.samples.len());
            for s in l.samples.drain(..) {
                match out.last_mut() {
                    Some(last) if last.0 == s.0 => *last = s,
                    _ => out.push(s),
                }
            }
            l.samples = out;
        }
    }

    /// The path from `from` to `to` (breadth-first over the links, either way).
    pub fn path(&self, from: &str, to: &str) -> Option<Path> {
        type Steps<'a> = Vec<(&'a str, (String, String), bool)>;
        let mut adj: HashMap<&str, Steps<'_>> = HashMap::new();
        for k in self.links.keys() {
            adj.entry(k.0.as_str())
                .or_default()
                .push((k.1.as_str(), k.clone(), true));
            adj.entry(k.1.as_str())
                .or_default()
                .push((k.0.as_str(), k.clone(), false));
        }
        if !adj.contains_key(from) || !adj.contains_key(to) {
            return None;
        }
        let mut prev: HashMap<&str, (&str, (String, String), bool)> = HashMap::new();
        let mut q = VecDeque::from([from]);
        let mut seen = std::collections::HashSet::from([from]);
        while let Some(f) = q.pop_front() {
            if f == to {
                break;
            }
            for (n, k, fwd) in adj.get(f).into_iter().flatten() {
                if seen.insert(n) {
                    prev.insert(n, (f, k.clone(), *fwd));
                    q.push_back(n);
                }
            }
        }
        if !seen.contains(to) {
            return None;
        }
        let mut path = Vec::new();
        let mut at = to;
        while at != from {
            let (p, k, fwd) = prev.get(at)?;
            path.push((k.clone(), *fwd));
            at = p;
        }
        path.reverse();
        Some(path)
    }

    /// `T_from_to` along `path` at `t`; `None` when a dynamic link has no
    /// transform at `t`.
    pub fn compose(&self, path: &Path, t: StampNs) -> Option<Isometry3<f64>> {
        let mut acc = Isometry3::identity();
        for (k, fwd) in path {
            let x = self.links.get(k)?.at(t)?;
            acc *= if *fwd { x } else { x.inverse() };
        }
        Some(acc)
    }

    /// The chain from `from` to `to` at the stamps of its most frequent
    /// dynamic link (a chain of static links only: one pose, at the latest
    /// static stamp).
    pub fn chain(&self, from: &str, to: &str) -> Option<Chain> {
        let path = self.path(from, to)?;
        let driver = path
            .iter()
            .filter(|(k, _)| self.links[k].is_dynamic())
            .max_by_key(|(k, _)| (self.links[k].samples.len(), std::cmp::Reverse(k.clone())))
            .map(|(k, _)| k.clone());
        let stamps: Vec<StampNs> = match &driver {
            Some(k) => self.links[k].samples.iter().map(|s| s.0).collect(),
            None => vec![
                path.iter()
                    .filter_map(|(k, _)| self.links[k].fixed.map(|f| f.0))
                    .max()
                    .unwrap_or(0),
            ],
        };
        let mut poses = Vec::with_capacity(stamps.len());
        let mut skipped = 0;
        for t in stamps {
            match self.compose(&path, t) {
                Some(p) => poses.push((t, p)),
                None => skipped += 1,
            }
        }
        Some(Chain {
            path,
            driver,
            poses,
            skipped,
        })
    }

    /// The tree as text: every link with its kind, count and span, then which
    /// frames connect to which (the connected groups).
    pub fn describe(&self) -> String {
        self.describe_for(&[])
    }

    /// [`TfTree::describe`], first saying which of `frames` are in no link.
    pub fn describe_for(&self, frames: &[&str]) -> String {
        let mut s = String::new();
        for f in frames {
            if !self.links.keys().any(|(p, c)| p == f || c == f) {
                s += &format!("  (frame '{f}' is in no link)\n");
            }
        }
        if self.links.is_empty() {
            return s + "  (no TF links: the log has no /tf or /tf_static messages)\n";
        }
        for ((p, c), l) in &self.links {
            if l.is_dynamic() {
                let (a, b) = (l.samples[0].0, l.samples[l.samples.len() - 1].0);
                s += &format!(
                    "  {p} -> {c}: dynamic, {} stamps, {} .. {} s\n",
                    l.samples.len(),
                    stamp_text(a),
                    stamp_text(b)
                );
            } else {
                s += &format!("  {p} -> {c}: static\n");
            }
        }
        for (i, g) in self.groups().iter().enumerate() {
            s += &format!("  connected group {}: {}\n", i + 1, g.join(", "));
        }
        s
    }

    /// The frames in groups that are connected to each other.
    pub fn groups(&self) -> Vec<Vec<String>> {
        let mut frames: Vec<&str> = Vec::new();
        for (p, c) in self.links.keys() {
            frames.push(p);
            frames.push(c);
        }
        frames.sort();
        frames.dedup();
        let mut groups: Vec<Vec<String>> = Vec::new();
        let mut done = std::collections::HashSet::new();
        for f in frames {
            if done.contains(f) {
                continue;
            }
            let mut g: Vec<String> = Vec::new();
            for (p, c) in self.links.keys() {
                if self.path(f, p).is_some() {
                    for x in [p, c] {
                        if done.insert(x.as_str()) {
                            g.push(x.clone());
                        }
                    }
                }
            }
            if done.insert(f) {
                g.push(f.to_string());
            }
            g.sort();
            groups.push(g);
        }
        groups
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(t: StampNs, p: &str, c: &str, x: f64, yaw: f64) -> TfLink {
        let (s, w) = ((yaw / 2.0).sin(), (yaw / 2.0).cos());
        TfLink {
            stamp_ns: t,
            parent: p.into(),
            child: c.into(),
            transform: [x, 0.0, 0.0, 0.0, 0.0, s, w],
        }
    }

    #[test]
    fn chain_walks_up_and_down_and_interpolates() {
        let mut tf = TfTree::default();
        // map -> odom (dynamic, 2 stamps), odom -> base (dynamic, 3 stamps),
        // map -> marker (static). Chain marker -> base: up to map, down to base.
        tf.add(link(0, "map", "odom", 0.0, 0.0), false);
        tf.add(link(2_000_000_000, "map", "odom", 2.0, 0.0), false);
        for (k, t) in [0i64, 1, 2].iter().enumerate() {
            tf.add(
                link(t * 1_000_000_000, "odom", "base", k as f64, 0.0),
                false,
            );
        }
        tf.add(
            link(0, "map", "marker", 0.0, std::f64::consts::FRAC_PI_2),
            true,
        );
        tf.finish();
        let c = tf.chain("marker", "base").expect("connected");
        assert_eq!(c.driver, Some(("odom".into(), "base".into())));
        assert_eq!(c.poses.len(), 3);
        // At t = 1 s: map->odom interpolated to x = 1, odom->base x = 1, so
        // base is at x = 2 in map; in marker (yawed 90 deg) that is y = -2.
        let (t, p) = c.poses[1];
        assert_eq!(t, 1_000_000_000);
        assert!((p.translation.vector - nalgebra::Vector3::new(0.0, -2.0, 0.0)).norm() < 1e-12);
        assert!(tf.path("marker", "nowhere").is_none());
    }
}
