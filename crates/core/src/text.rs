//! Text helpers for the pages tagtwin writes.

/// `s` with the characters that are special in HTML text and in
/// double-quoted attribute values (`& < > "`) replaced by entities.
///
/// ```
/// use tagtwin_core::text::escape_html;
/// assert_eq!(escape_html(r#"<a href="x">&</a>"#), "&lt;a href=&quot;x&quot;&gt;&amp;&lt;/a&gt;");
/// ```
pub fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_html_escapes_each_special_character_once() {
        assert_eq!(escape_html("plain text"), "plain text");
        assert_eq!(escape_html("a & b"), "a &amp; b");
        // An existing entity is escaped again, not left alone.
        assert_eq!(escape_html("&lt;"), "&amp;lt;");
        assert_eq!(escape_html("<script>"), "&lt;script&gt;");
        assert_eq!(escape_html("say \"hi\""), "say &quot;hi&quot;");
    }
}
