//! Plain-text tables with aligned columns, shared by the `table()` renderers.

/// Column alignment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Align {
    Left,
    Right,
}

/// A table: a header row and data rows, rendered with columns padded to the
/// widest cell and separated by two spaces, a dashed rule under the header.
pub(crate) struct Table {
    headers: Vec<String>,
    align: Vec<Align>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these columns; the first is left-aligned, the rest right.
    pub(crate) fn new(headers: &[&str]) -> Self {
        let align = (0..headers.len())
            .map(|i| if i == 0 { Align::Left } else { Align::Right })
            .collect();
        Table {
            headers: headers.iter().map(|h| h.to_string()).collect(),
            align,
            rows: Vec::new(),
        }
    }

    /// Set the alignment of column `i`.
    pub(crate) fn align(mut self, i: usize, a: Align) -> Self {
        if let Some(slot) = self.align.get_mut(i) {
            *slot = a;
        }
        self
    }

    /// Append a row (missing cells render empty, extra cells are dropped).
    pub(crate) fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    /// Render with `indent` spaces before every line; each line ends in `\n`.
    pub(crate) fn render(&self, indent: usize) -> String {
        let mut width: Vec<usize> = self.headers.iter().map(|h| h.chars().count()).collect();
        for r in &self.rows {
            for (w, c) in width.iter_mut().zip(r.iter()) {
                *w = (*w).max(c.chars().count());
            }
        }
        let pad = " ".repeat(indent);
        let mut out = String::new();
        let line = |cells: &[String], out: &mut String| {
            let mut s = pad.clone();
            for (i, (w, a)) in width.iter().zip(&self.align).enumerate() {
                let c = cells.get(i).map(String::as_str).unwrap_or("");
                let fill = w.saturating_sub(c.chars().count());
                if i > 0 {
                    s.push_str("  ");
                }
                match a {
                    Align::Left => {
                        s.push_str(c);
                        s.push_str(&" ".repeat(fill));
                    }
                    Align::Right => {
                        s.push_str(&" ".repeat(fill));
                        s.push_str(c);
                    }
                }
            }
            out.push_str(s.trim_end());
            out.push('\n');
        };
        line(&self.headers, &mut out);
        let rule: Vec<String> = width.iter().map(|w| "-".repeat(*w)).collect();
        line(&rule, &mut out);
        for r in &self.rows {
            line(r, &mut out);
        }
        out
    }
}

/// `x` with `decimals` decimals, or `-` when absent or not finite.
pub(crate) fn num(x: Option<f64>, decimals: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.decimals$}"),
        _ => "-".to_string(),
    }
}

/// A fraction in `[0, 1]` as a percentage with one decimal.
pub(crate) fn pct(f: f64) -> String {
    if f.is_finite() {
        format!("{:.1}%", 100.0 * f)
    } else {
        "-".to_string()
    }
}

/// A key/value section: `title` then `key: value` lines with keys padded.
pub(crate) fn section(title: &str, items: &[(String, String)]) -> String {
    let mut out = format!("{title}\n");
    let w = items
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0);
    for (k, v) in items {
        let fill = w - k.chars().count();
        out.push_str(&format!("  {k}:{} {v}\n", " ".repeat(fill)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_align() {
        let mut t = Table::new(&["name", "value"]);
        t.row(vec!["a".into(), "1.0".into()]);
        t.row(vec!["longer".into(), "10.25".into()]);
        let s = t.render(0);
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "name    value");
        assert_eq!(lines[1], "------  -----");
        assert_eq!(lines[2], "a         1.0");
        assert_eq!(lines[3], "longer  10.25");
    }
}
