//! The HTML report: one self-contained file, styles inline, plots as inline SVG. Every
//! string that comes from the input (file and column names) is escaped.

use std::fmt::Write;

/// Escape text for HTML content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A report under construction: sections of HTML, in order.
pub struct Html {
    title: String,
    body: String,
}

const STYLE: &str =
    "body{font-family:system-ui,sans-serif;max-width:1040px;margin:2em auto;padding:0 1em;color:#222}\
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:2em;border-bottom:1px solid #ccc}\
.verdict{padding:.8em 1em;border-radius:6px;font-size:1.2em;font-weight:600}\
.accept{background:#e3f5e1;color:#14551a}.reject{background:#fbe3e1;color:#7a1410}\
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}\
th{background:#f3f3f3}td.l,th.l{text-align:left}figure{margin:1em 0}figcaption{color:#555;font-size:.9em}\
svg{max-width:100%;height:auto}code{background:#f3f3f3;padding:0 .2em}";

impl Html {
    pub fn new(title: &str) -> Self {
        Html { title: escape(title), body: String::new() }
    }

    /// Raw HTML, already escaped by the caller.
    pub fn raw(&mut self, html: &str) -> &mut Self {
        self.body.push_str(html);
        self.body.push('\n');
        self
    }

    /// A heading and a section id.
    pub fn section(&mut self, id: &str, heading: &str) -> &mut Self {
        let _ = writeln!(self.body, "<h2 id=\"{}\">{}</h2>", escape(id), escape(heading));
        self
    }

    /// A paragraph of plain text.
    pub fn text(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
        self
    }

    /// A figure holding an inline SVG (made by us, not from input) and a caption.
    pub fn figure(&mut self, id: &str, svg: &str, caption: &str) -> &mut Self {
        // Drop any XML prolog: inline SVG must start at the <svg> element.
        let start = svg.find("<svg").unwrap_or(0);
        let _ = writeln!(
            self.body,
            "<figure id=\"{}\">{}<figcaption>{}</figcaption></figure>",
            escape(id),
            &svg[start..],
            escape(caption)
        );
        self
    }

    /// A table: header cells, then rows; the first column is left-aligned.
    pub fn table(&mut self, class: &str, header: &[&str], rows: &[Vec<String>]) -> &mut Self {
        let _ = write!(self.body, "<table class=\"{}\"><tr>", escape(class));
        for (k, h) in header.iter().enumerate() {
            let _ = write!(self.body, "<th{}>{}</th>", if k == 0 { " class=\"l\"" } else { "" }, escape(h));
        }
        self.body.push_str("</tr>");
        for row in rows {
            self.body.push_str("<tr>");
            for (k, cell) in row.iter().enumerate() {
                let _ = write!(
                    self.body,
                    "<td{}>{}</td>",
                    if k == 0 { " class=\"l\"" } else { "" },
                    escape(cell)
                );
            }
            self.body.push_str("</tr>");
        }
        self.body.push_str("</table>\n");
        self
    }

    pub fn finish(&self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n\
             <style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n{}</body>\n</html>\n",
            self.title, self.title, self.body
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_strings_are_escaped() {
        assert_eq!(escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
        let mut h = Html::new("<script>alert(1)</script>");
        h.text("x & y").table("t", &["<th>"], &[vec!["<td>".into()]]);
        let out = h.finish();
        assert!(!out.contains("<script>") && out.contains("&lt;script&gt;"));
        assert!(out.contains("x &amp; y") && out.contains("&lt;td&gt;"));
    }
}
