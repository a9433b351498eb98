//! A small document model rendered both as Markdown (`report.md`) and as
//! one self-contained HTML page (`report.html`, figures inline).
//!
//! Text uses two inline marks, written the Markdown way: `` `code` `` and
//! `**bold**`; the HTML renderer escapes everything else.

/// A table: a header row and body rows of preformatted cells.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// Column headers.
    pub header: Vec<String>,
    /// Body rows (each as long as the header).
    pub rows: Vec<Vec<String>>,
    /// Notes printed under the table.
    pub notes: Vec<String>,
}

/// One block of the document.
#[derive(Debug, Clone)]
pub enum Block {
    /// A heading of level 1 to 3.
    Heading(u8, String),
    /// A paragraph.
    Para(String),
    /// A bulleted list.
    List(Vec<String>),
    /// A table.
    Table(Table),
    /// A figure: the SVG file written beside the report, its caption and
    /// its text (inlined in HTML).
    Figure {
        /// File name in the results folder.
        file: String,
        /// Caption.
        caption: String,
        /// The SVG document.
        svg: String,
    },
    /// A code block.
    Code {
        /// Language tag (Markdown only).
        lang: String,
        /// The text.
        text: String,
    },
}

/// A document: a title and blocks.
#[derive(Debug, Clone, Default)]
pub struct Doc {
    /// Title (the page title in HTML, the level-1 heading in Markdown).
    pub title: String,
    /// The blocks in order.
    pub blocks: Vec<Block>,
}

impl Doc {
    /// Appends a heading.
    pub fn h(&mut self, level: u8, text: impl Into<String>) {
        self.blocks.push(Block::Heading(level, text.into()));
    }

    /// Appends a paragraph.
    pub fn p(&mut self, text: impl Into<String>) {
        self.blocks.push(Block::Para(text.into()));
    }

    /// Appends a list (nothing if empty).
    pub fn list(&mut self, items: Vec<String>) {
        if !items.is_empty() {
            self.blocks.push(Block::List(items));
        }
    }

    /// Appends a table.
    pub fn table(&mut self, t: Table) {
        self.blocks.push(Block::Table(t));
    }

    /// Renders the document as GitHub-flavoured Markdown; figures become
    /// image links to their files.
    pub fn to_markdown(&self) -> String {
        let mut out = format!("# {}\n\n", self.title);
        for b in &self.blocks {
            match b {
                Block::Heading(l, t) => {
                    out.push_str(&format!("{} {t}\n\n", "#".repeat(*l as usize + 1)))
                }
                Block::Para(t) => out.push_str(&format!("{t}\n\n")),
                Block::List(items) => {
                    for i in items {
                        out.push_str(&format!("- {i}\n"));
                    }
                    out.push('\n');
                }
                Block::Table(t) => {
                    let row = |cells: &[String]| {
                        let c: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
                        format!("| {} |\n", c.join(" | "))
                    };
                    out.push_str(&row(&t.header));
                    let mut sep = vec!["---".to_string()];
                    sep.extend(std::iter::repeat_n("---:".to_string(), t.header.len() - 1));
                    out.push_str(&format!("| {} |\n", sep.join(" | ")));
                    for r in &t.rows {
                        out.push_str(&row(r));
                    }
                    out.push('\n');
                    for n in &t.notes {
                        out.push_str(&format!("{n}\n\n"));
                    }
                }
                Block::Figure { file, caption, .. } => {
                    out.push_str(&format!("![{caption}]({file})\n\n*{caption}*\n\n"))
                }
                Block::Code { lang, text } => {
                    out.push_str(&format!("```{lang}\n{}\n```\n\n", text.trim_end()))
                }
            }
        }
        out
    }

    /// Renders the document as one self-contained HTML page: inline CSS,
    /// the SVG figures inline, no scripts and no external resources.
    pub fn to_html(&self) -> String {
        let mut out = String::new();
        out.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
        out.push_str(&format!("<title>{}</title>\n", escape(&self.title)));
        out.push_str(CSS);
        out.push_str("</head>\n<body>\n");
        out.push_str(&format!("<h1>{}</h1>\n", inline(&self.title)));
        let toc: Vec<&String> = self
            .blocks
            .iter()
            .filter_map(|b| match b {
                Block::Heading(1, t) => Some(t),
                _ => None,
            })
            .collect();
        if toc.len() > 1 {
            out.push_str("<nav><ul>\n");
            for t in toc {
                out.push_str(&format!(
                    "<li><a href=\"#{}\">{}</a></li>\n",
                    slug(t),
                    inline(t)
                ));
            }
            out.push_str("</ul></nav>\n");
        }
        for b in &self.blocks {
            match b {
                Block::Heading(l, t) => {
                    let l = l + 1;
                    let id = slug(t);
                    out.push_str(&format!("<h{l} id=\"{id}\">{}</h{l}>\n", inline(t)));
                }
                Block::Para(t) => out.push_str(&format!("<p>{}</p>\n", inline(t))),
                Block::List(items) => {
                    out.push_str("<ul>\n");
                    for i in items {
                        out.push_str(&format!("<li>{}</li>\n", inline(i)));
                    }
                    out.push_str("</ul>\n");
                }
                Block::Table(t) => {
                    out.push_str("<div class=\"tw\"><table>\n<thead><tr>");
                    for h in &t.header {
                        out.push_str(&format!("<th>{}</th>", inline(h)));
                    }
                    out.push_str("</tr></thead>\n<tbody>\n");
                    for r in &t.rows {
                        out.push_str("<tr>");
                        for (i, c) in r.iter().enumerate() {
                            let tag = if i == 0 { "th" } else { "td" };
                            out.push_str(&format!("<{tag}>{}</{tag}>", inline(c)));
                        }
                        out.push_str("</tr>\n");
                    }
                    out.push_str("</tbody>\n</table></div>\n");
                    for n in &t.notes {
                        out.push_str(&format!("<p class=\"note\">{}</p>\n", inline(n)));
                    }
                }
                Block::Figure { file, caption, svg } => {
                    out.push_str(&format!(
                        "<figure id=\"{}\">\n{}\n<figcaption>{}</figcaption>\n</figure>\n",
                        slug(file),
                        strip_xml_prolog(svg),
                        inline(caption)
                    ));
                }
                Block::Code { text, .. } => {
                    out.push_str(&format!("<pre><code>{}</code></pre>\n", escape(text)))
                }
            }
        }
        out.push_str("</body>\n</html>\n");
        out
    }
}

const CSS: &str = "<style>\n\
body { font-family: sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em; line-height: 1.45; color: #222; }\n\
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }\n\
th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: right; }\n\
thead th { background: #eee; text-align: center; }\n\
tbody th { text-align: left; font-weight: normal; background: #f7f7f7; }\n\
.tw { overflow-x: auto; }\n\
.note { font-size: 0.85em; color: #444; }\n\
figure { margin: 1em 0; }\n\
figure svg { max-width: 100%; height: auto; }\n\
figcaption { font-size: 0.9em; color: #444; }\n\
pre { background: #f5f5f5; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }\n\
code { background: #f2f2f2; padding: 0 0.2em; }\n\
</style>\n";

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// Escapes text and turns `` `code` `` and `**bold**` into HTML.
fn inline(s: &str) -> String {
    let mut out = String::new();
    for (i, part) in s.split('`').enumerate() {
        if i % 2 == 1 {
            out.push_str(&format!("<code>{}</code>", escape(part)));
        } else {
            for (j, p) in part.split("**").enumerate() {
                if j % 2 == 1 {
                    out.push_str(&format!("<strong>{}</strong>", escape(p)));
                } else {
                    out.push_str(&escape(p));
                }
            }
        }
    }
    out
}

fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    out.trim_matches('-').to_string()
}

/// The SVG element for inlining in HTML5: without an XML prolog and
/// without the namespace attribute (implied for `<svg>` in HTML), so that
/// the page names no URL at all.
fn strip_xml_prolog(svg: &str) -> String {
    let body = match svg.find("<svg") {
        Some(i) => &svg[i..],
        None => svg,
    };
    body.replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_marks_and_escaping() {
        assert_eq!(
            inline("a `x<y` **b** & c"),
            "a <code>x&lt;y</code> <strong>b</strong> &amp; c"
        );
        let mut d = Doc {
            title: "T".into(),
            ..Doc::default()
        };
        d.table(Table {
            header: vec!["".into(), "a|b".into()],
            rows: vec![vec!["r".into(), "1".into()]],
            notes: vec![],
        });
        let md = d.to_markdown();
        assert!(md.contains("| a\\|b |") && md.contains("| r | 1 |"), "{md}");
        assert!(d.to_html().contains("<th>r</th><td>1</td>"));
    }
}
