//! The one escaping point for text from files (feature names, titles, paths, metadata) on its
//! way into what the project writes for people to open: SVG and HTML ([`xml`]), Markdown
//! ([`markdown`]), and texts handed to plotters, which XML-escapes by itself ([`printable`]).
//! Tree and dataset files travel between people, so a name may be `<script>` or `]]>`.

use std::borrow::Cow;

/// Whether XML 1.0 allows `c` in a document (tab, newline and carriage return are the only
/// controls it allows; U+FFFE and U+FFFF are not characters).
fn xml_char(c: char) -> bool {
    matches!(c, '\t' | '\n' | '\r') || !(c.is_control() || c == '\u{FFFE}' || c == '\u{FFFF}')
}

/// `text` with every control character (newlines included) and non-character replaced by
/// U+FFFD, so it is one printable line: for labels that a library escapes itself.
pub fn printable(text: &str) -> Cow<'_, str> {
    if text.chars().all(|c| !c.is_control() && xml_char(c)) {
        Cow::Borrowed(text)
    } else {
        Cow::Owned(
            text.chars()
                .map(|c| {
                    if c.is_control() || !xml_char(c) {
                        '\u{FFFD}'
                    } else {
                        c
                    }
                })
                .collect(),
        )
    }
}

/// `text` as XML character data or an attribute value (SVG, HTML): `& < > " '` as entities,
/// and characters XML does not allow (controls other than tab, newline, return) as U+FFFD.
pub fn xml(text: &str) -> Cow<'_, str> {
    if text
        .chars()
        .all(|c| xml_char(c) && !matches!(c, '&' | '<' | '>' | '"' | '\''))
    {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 16);
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c if !xml_char(c) => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    Cow::Owned(out)
}

/// `text` as literal Markdown inline text (CommonMark): every ASCII punctuation character
/// backslash-escaped (so no emphasis, link, HTML tag, entity or table cell starts), controls
/// (newlines included, which would end a table row) as U+FFFD.
pub fn markdown(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 16);
    for c in text.chars() {
        if c.is_ascii_punctuation() {
            out.push('\\');
            out.push(c);
        } else if c.is_control() {
            out.push('\u{FFFD}');
        } else {
            out.push(c);
        }
    }
    out
}

/// `text` as a Markdown code span for a table cell: shown verbatim (nothing inside is markup),
/// fenced by one more backtick than its longest run of backticks, padded when it starts or ends
/// with one; `|` as `\|` (GitHub tables split cells at a bare pipe even inside code spans, and
/// show the escaped one as `|`); controls as U+FFFD (a newline would end the row).
pub fn code_span(text: &str) -> String {
    let text = printable(text).replace('|', "\\|");
    let (mut longest, mut run) = (0, 0);
    for c in text.chars() {
        run = if c == '`' { run + 1 } else { 0 };
        longest = longest.max(run);
    }
    let fence = "`".repeat(longest + 1);
    let pad = if text.starts_with('`') || text.ends_with('`') || text.is_empty() {
        " "
    } else {
        ""
    };
    format!("{fence}{pad}{text}{pad}{fence}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_escapes_markup_and_replaces_what_xml_forbids() {
        assert_eq!(xml("pole_angle"), "pole_angle");
        assert!(matches!(xml("plain"), Cow::Borrowed(_)));
        assert_eq!(
            xml("<script>alert('x')</script> & \"]]>\""),
            "&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt; &amp; &quot;]]&gt;&quot;"
        );
        assert_eq!(
            xml("a\u{0}b\u{1b}c\nd\u{FFFF}"),
            "a\u{FFFD}b\u{FFFD}c\nd\u{FFFD}"
        );
        assert_eq!(
            xml("\u{200F}rtl"),
            "\u{200F}rtl",
            "format marks are characters"
        );
    }

    #[test]
    fn markdown_text_cannot_open_markup_or_end_a_row() {
        assert_eq!(markdown("a|b"), "a\\|b");
        assert_eq!(
            markdown("<img src=x onerror=alert(1)>"),
            "\\<img src\\=x onerror\\=alert\\(1\\)\\>"
        );
        assert_eq!(
            markdown("*[x](javascript:y)*"),
            "\\*\\[x\\]\\(javascript\\:y\\)\\*"
        );
        assert_eq!(markdown("two\nlines"), "two\u{FFFD}lines");
        assert_eq!(markdown("café 1"), "café 1");
    }

    #[test]
    fn code_spans_hold_any_name_verbatim() {
        assert_eq!(code_span("train__cartpole__crl"), "`train__cartpole__crl`");
        assert_eq!(code_span("a`b"), "``a`b``");
        assert_eq!(code_span("``x"), "``` ``x ```");
        assert_eq!(code_span("<b>|x"), "`<b>\\|x`");
        assert_eq!(code_span("line\nbreak"), "`line\u{FFFD}break`");
    }

    #[test]
    fn printable_keeps_one_line() {
        assert_eq!(printable("a<b"), "a<b");
        assert_eq!(printable("a\nb\tc"), "a\u{FFFD}b\u{FFFD}c");
    }
}
