//! A small document model rendered to Markdown and self-contained HTML.
//!
//! A [`Report`] has a title, leading blocks and [`Section`]s of [`Block`]s: paragraphs, bullet
//! lists, [`Table`]s (header + rows), [`Figure`]s (image files referenced by a path relative to
//! the report's folder) and preformatted text. All text is plain: Markdown and HTML special
//! characters are escaped, so a condition name like `a_b|c<d>` renders literally.
//!
//! [`VsTable`] builds the "thesis vs this run" tables: one row per quantity with the thesis's
//! number ([`Thesis::Value`]) or the marker "figure only" where the thesis shows the result only
//! in a figure ([`Thesis::FigureOnly`]), beside this run's value.
//!
//! [`Report::write`] writes `report.md` and `report.html` into a folder atomically.

use std::path::{Path, PathBuf};

use purkinje_analysis::metrics::MeanStd;
use purkinje_core::io::{IoError, write_atomic};

use crate::plot::PlotFiles;

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A table row has a different number of cells than the header.
    #[error("table \"{caption}\": row {row} has {found} cells, the header has {expected}")]
    RowWidth {
        /// The table's caption.
        caption: String,
        /// 0-based row index.
        row: usize,
        /// Cells in that row.
        found: usize,
        /// Cells in the header.
        expected: usize,
    },
    /// Writing a file failed.
    #[error(transparent)]
    Io(#[from] IoError),
}

/// A table: caption, header, rows of cells (as many as the header).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Table {
    /// Caption shown above the table (may be empty).
    pub caption: String,
    /// Column names.
    pub header: Vec<String>,
    /// Rows of cells.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// An empty table with these columns.
    pub fn new<S: Into<String>>(
        caption: impl Into<String>,
        header: impl IntoIterator<Item = S>,
    ) -> Self {
        Self {
            caption: caption.into(),
            header: header.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row.
    pub fn push_row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) {
        self.rows.push(cells.into_iter().map(Into::into).collect());
    }

    fn check(&self) -> Result<(), ReportError> {
        for (row, r) in self.rows.iter().enumerate() {
            if r.len() != self.header.len() {
                return Err(ReportError::RowWidth {
                    caption: self.caption.clone(),
                    row,
                    found: r.len(),
                    expected: self.header.len(),
                });
            }
        }
        Ok(())
    }
}

/// A figure: an image file (PNG, shown) and optionally its SVG twin (linked), both given as
/// paths relative to the report's folder.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Figure {
    /// Caption under the image.
    pub caption: String,
    /// Image shown, relative to the report's folder (e.g. `plots/mse.png`).
    pub image: String,
    /// Vector version, relative to the report's folder (linked beside the image).
    pub svg: Option<String>,
}

impl Figure {
    /// A figure showing `files.png` and linking `files.svg`, with paths made relative to
    /// `report_dir` (a file outside it is referenced by its path as given).
    pub fn from_plot(files: &PlotFiles, report_dir: &Path, caption: impl Into<String>) -> Self {
        Self {
            caption: caption.into(),
            image: relative(&files.png, report_dir),
            svg: Some(relative(&files.svg, report_dir)),
        }
    }
}

fn relative(path: &Path, dir: &Path) -> String {
    let rel = path.strip_prefix(dir).unwrap_or(path);
    // forward slashes in URLs on every platform
    rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/")
}

/// A piece of a section.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum Block {
    /// A paragraph of plain text.
    Paragraph(String),
    /// A bullet list of plain-text items.
    List(Vec<String>),
    /// A table.
    Table(Table),
    /// A figure.
    Figure(Figure),
    /// Preformatted text (a command, a config), shown verbatim in a code block.
    Code(String),
}

/// A titled section.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Section {
    /// Heading.
    pub heading: String,
    /// Content, in order.
    pub blocks: Vec<Block>,
}

impl Section {
    /// An empty section.
    pub fn new(heading: impl Into<String>) -> Self {
        Self { heading: heading.into(), blocks: Vec::new() }
    }

    /// Appends a paragraph.
    pub fn paragraph(&mut self, text: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Paragraph(text.into()));
        self
    }

    /// Appends a bullet list.
    pub fn list<S: Into<String>>(&mut self, items: impl IntoIterator<Item = S>) -> &mut Self {
        self.blocks.push(Block::List(items.into_iter().map(Into::into).collect()));
        self
    }

    /// Appends a table.
    pub fn table(&mut self, table: Table) -> &mut Self {
        self.blocks.push(Block::Table(table));
        self
    }

    /// Appends a figure.
    pub fn figure(&mut self, figure: Figure) -> &mut Self {
        self.blocks.push(Block::Figure(figure));
        self
    }

    /// Appends preformatted text.
    pub fn code(&mut self, text: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Code(text.into()));
        self
    }
}

/// What the thesis reports for a quantity.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum Thesis {
    /// A number (with unit) the thesis states, e.g. "1901 px²".
    Value(String),
    /// The thesis shows this only in a figure, without a number.
    FigureOnly,
    /// The thesis does not measure this (something purkinje adds).
    NotInThesis,
}

impl Thesis {
    /// The cell text.
    pub fn cell(&self) -> String {
        match self {
            Thesis::Value(v) => v.clone(),
            Thesis::FigureOnly => "figure only".into(),
            Thesis::NotInThesis => "—".into(),
        }
    }
}

/// One row of a "thesis vs this run" table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VsRow {
    /// What is compared (e.g. "best MSE, reBASICS both paths").
    pub quantity: String,
    /// The thesis's value or marker.
    pub thesis: Thesis,
    /// This run's value, formatted (see [`fmt_mean_std`], [`fmt_num`]).
    pub this_run: String,
    /// Remark (e.g. where the thesis states it, or why they differ); may be empty.
    pub note: String,
}

/// A "thesis vs this run" table.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct VsTable {
    /// Caption.
    pub caption: String,
    /// Rows.
    pub rows: Vec<VsRow>,
}

impl VsTable {
    /// An empty table.
    pub fn new(caption: impl Into<String>) -> Self {
        Self { caption: caption.into(), rows: Vec::new() }
    }

    /// Appends a row and returns the table (for chaining).
    pub fn row(
        mut self,
        quantity: impl Into<String>,
        thesis: Thesis,
        this_run: impl Into<String>,
        note: impl Into<String>,
    ) -> Self {
        self.rows.push(VsRow {
            quantity: quantity.into(),
            thesis,
            this_run: this_run.into(),
            note: note.into(),
        });
        self
    }

    /// As a plain [`Table`] with columns quantity | thesis | this run | note.
    pub fn to_table(&self) -> Table {
        let mut t = Table::new(self.caption.clone(), ["quantity", "thesis", "this run", "note"]);
        for r in &self.rows {
            t.push_row([r.quantity.clone(), r.thesis.cell(), r.this_run.clone(), r.note.clone()]);
        }
        t
    }
}

/// A number with `decimals` decimals; "—" for NaN, "∞"/"−∞" for infinities.
pub fn fmt_num(v: f64, decimals: usize) -> String {
    if v.is_nan() {
        "—".into()
    } else if v.is_infinite() {
        if v > 0.0 { "∞".into() } else { "−∞".into() }
    } else {
        format!("{v:.decimals$}")
    }
}

/// "mean ± std (n = k)"; the "± std" part is left out when std is NaN (a single run).
pub fn fmt_mean_std(m: &MeanStd, decimals: usize) -> String {
    if m.std.is_finite() {
        format!("{} ± {} (n = {})", fmt_num(m.mean, decimals), fmt_num(m.std, decimals), m.n)
    } else {
        format!("{} (n = {})", fmt_num(m.mean, decimals), m.n)
    }
}

/// A count per run (a training step, a number of steps) over `n` runs: the integer itself for
/// one run ("28"), the mean with what it is a mean of for several ("12.3 (mean of 3)"), "—"
/// for none (or a NaN mean).
pub fn fmt_count_mean(mean: f64, n: usize) -> String {
    if mean.is_nan() || n == 0 {
        "—".into()
    } else if n == 1 {
        fmt_num(mean, 0)
    } else {
        format!("{} (mean of {n})", fmt_num(mean, 1))
    }
}

/// A p-value: 3 significant digits, or "< 1e-6".
pub fn fmt_p(p: f64) -> String {
    if p.is_nan() {
        "—".into()
    } else if p < 1e-6 {
        "< 1e-6".into()
    } else if p < 0.001 {
        format!("{p:.2e}")
    } else {
        format!("{p:.4}")
    }
}

/// A report: title, leading blocks, sections.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Report {
    /// Document title.
    pub title: String,
    /// Blocks before the first section (e.g. a summary).
    pub intro: Vec<Block>,
    /// Sections, in order.
    pub sections: Vec<Section>,
}

/// The files [`Report::write`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportFiles {
    /// `report.md`.
    pub markdown: PathBuf,
    /// `report.html`.
    pub html: PathBuf,
}

const CSS: &str = "body{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;max-width:62rem;\
margin:2rem auto;padding:0 1rem;line-height:1.45;color:#222}\
h1{border-bottom:2px solid #ccc;padding-bottom:.3rem}h2{margin-top:2rem;border-bottom:1px solid #ddd}\
table{border-collapse:collapse;margin:1rem 0}caption{caption-side:top;text-align:left;\
font-weight:bold;padding:.3rem 0}th,td{border:1px solid #ccc;padding:.3rem .6rem;text-align:left}\
th{background:#f3f3f3}tr:nth-child(even) td{background:#fafafa}\
figure{margin:1.2rem 0}figure img{max-width:100%;border:1px solid #eee}\
figcaption{font-size:.92rem;color:#444}pre{background:#f6f6f6;padding:.6rem;overflow-x:auto}";

impl Report {
    /// An empty report.
    pub fn new(title: impl Into<String>) -> Self {
        Self { title: title.into(), intro: Vec::new(), sections: Vec::new() }
    }

    /// Appends a section and returns it for filling.
    pub fn section(&mut self, heading: impl Into<String>) -> &mut Section {
        self.sections.push(Section::new(heading));
        let last = self.sections.len() - 1;
        &mut self.sections[last]
    }

    fn check(&self) -> Result<(), ReportError> {
        let blocks = self.intro.iter().chain(self.sections.iter().flat_map(|s| &s.blocks));
        for b in blocks {
            if let Block::Table(t) = b {
                t.check()?;
            }
        }
        Ok(())
    }

    /// The report as Markdown (CommonMark with pipe tables).
    pub fn to_markdown(&self) -> Result<String, ReportError> {
        self.check()?;
        let mut out = format!("# {}\n\n", md_escape(&self.title));
        for b in &self.intro {
            md_block(&mut out, b);
        }
        for s in &self.sections {
            out.push_str(&format!("## {}\n\n", md_escape(&s.heading)));
            for b in &s.blocks {
                md_block(&mut out, b);
            }
        }
        Ok(out)
    }

    /// The report as one self-contained HTML page (inline CSS; images by relative path).
    pub fn to_html(&self) -> Result<String, ReportError> {
        self.check()?;
        let title = html_escape(&self.title);
        let mut out = format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>{title}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<h1>{title}</h1>\n"
        );
        for b in &self.intro {
            html_block(&mut out, b);
        }
        for s in &self.sections {
            out.push_str(&format!("<h2>{}</h2>\n", html_escape(&s.heading)));
            for b in &s.blocks {
                html_block(&mut out, b);
            }
        }
        out.push_str("</body>\n</html>\n");
        Ok(out)
    }

    /// Writes `dir/report.md` and `dir/report.html` atomically.
    pub fn write(&self, dir: &Path) -> Result<ReportFiles, ReportError> {
        let md = self.to_markdown()?;
        let html = self.to_html()?;
        let files = ReportFiles { markdown: dir.join("report.md"), html: dir.join("report.html") };
        write_atomic(&files.markdown, md.as_bytes())?;
        write_atomic(&files.html, html.as_bytes())?;
        Ok(files)
    }
}

/// Escapes Markdown's special characters (and a leading list marker) so `text` renders
/// literally; `(`, `)`, `!` need no escape once `[` and `]` are escaped. Newlines become
/// spaces (used for headings and table cells; paragraphs keep their line breaks).
pub fn md_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 1);
    // a leading list marker would start a (nested) list in a list item or paragraph
    if text.starts_with(['+', '-']) {
        out.push('\\');
    }
    for c in text.chars() {
        match c {
            '\\' | '`' | '*' | '_' | '[' | ']' | '<' | '>' | '#' | '|' | '~' => {
                out.push('\\');
                out.push(c);
            }
            '&' => out.push_str("&amp;"),
            '\n' | '\r' => out.push(' '),
            _ => out.push(c),
        }
    }
    out
}

fn md_paragraph(text: &str) -> String {
    // keep line breaks within a paragraph, but a blank line would end it: fold those
    text.lines()
        .map(|l| md_escape(l.trim_start()))
        .filter(|l| !l.is_empty())
        .map(|l| {
            // a line that would start a list item or a setext underline: escape its marker
            let digits = l.chars().take_while(char::is_ascii_digit).count();
            if l.starts_with('=') {
                format!("\\{l}")
            } else if digits > 0 && l[digits..].starts_with(['.', ')']) {
                format!("{}\\{}", &l[..digits], &l[digits..])
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn md_url(path: &str) -> String {
    // angle-bracket form allows spaces and parentheses; escape the brackets themselves
    format!("<{}>", path.replace('<', "%3C").replace('>', "%3E"))
}

fn md_block(out: &mut String, b: &Block) {
    match b {
        Block::Paragraph(p) => {
            out.push_str(&md_paragraph(p));
            out.push_str("\n\n");
        }
        Block::List(items) => {
            for i in items {
                out.push_str(&format!("- {}\n", md_escape(i)));
            }
            out.push('\n');
        }
        Block::Table(t) => {
            if !t.caption.is_empty() {
                out.push_str(&format!("**{}**\n\n", md_escape(&t.caption)));
            }
            let row = |cells: &[String]| {
                let c: Vec<String> = cells.iter().map(|c| md_escape(c)).collect();
                format!("| {} |\n", c.join(" | "))
            };
            out.push_str(&row(&t.header));
            out.push_str(&format!("|{}\n", "---|".repeat(t.header.len().max(1))));
            for r in &t.rows {
                out.push_str(&row(r));
            }
            out.push('\n');
        }
        Block::Figure(f) => {
            out.push_str(&format!("![{}]({})\n\n", md_escape(&f.caption), md_url(&f.image)));
            out.push_str(&format!("*{}*", md_escape(&f.caption)));
            if let Some(svg) = &f.svg {
                out.push_str(&format!(" ([SVG]({}))", md_url(svg)));
            }
            out.push_str("\n\n");
        }
        Block::Code(c) => {
            // a fence longer than any backtick run inside
            let longest = c.split(|ch| ch != '`').map(str::len).max().unwrap_or(0);
            let fence = "`".repeat(longest.max(2) + 1);
            out.push_str(&format!("{fence}\n{c}\n{fence}\n\n"));
        }
    }
}

/// Escapes HTML's special characters (`& < > " '`).
pub fn html_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

fn html_url(path: &str) -> String {
    let enc: String = path
        .chars()
        .map(|c| match c {
            ' ' => "%20".to_string(),
            '#' => "%23".to_string(),
            '?' => "%3F".to_string(),
            _ => c.to_string(),
        })
        .collect();
    html_escape(&enc)
}

fn html_block(out: &mut String, b: &Block) {
    match b {
        Block::Paragraph(p) => out.push_str(&format!("<p>{}</p>\n", html_escape(p))),
        Block::List(items) => {
            out.push_str("<ul>\n");
            for i in items {
                out.push_str(&format!("<li>{}</li>\n", html_escape(i)));
            }
            out.push_str("</ul>\n");
        }
        Block::Table(t) => {
            out.push_str("<table>\n");
            if !t.caption.is_empty() {
                out.push_str(&format!("<caption>{}</caption>\n", html_escape(&t.caption)));
            }
            out.push_str("<thead><tr>");
            for h in &t.header {
                out.push_str(&format!("<th>{}</th>", html_escape(h)));
            }
            out.push_str("</tr></thead>\n<tbody>\n");
            for r in &t.rows {
                out.push_str("<tr>");
                for c in r {
                    out.push_str(&format!("<td>{}</td>", html_escape(c)));
                }
                out.push_str("</tr>\n");
            }
            out.push_str("</tbody>\n</table>\n");
        }
        Block::Figure(f) => {
            let cap = html_escape(&f.caption);
            out.push_str(&format!(
                "<figure>\n<img src=\"{}\" alt=\"{cap}\">\n<figcaption>{cap}",
                html_url(&f.image)
            ));
            if let Some(svg) = &f.svg {
                out.push_str(&format!(" (<a href=\"{}\">SVG</a>)", html_url(svg)));
            }
            out.push_str("</figcaption>\n</figure>\n");
        }
        Block::Code(c) => out.push_str(&format!("<pre><code>{}</code></pre>\n", html_escape(c))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_escapes_specials() {
        assert_eq!(md_escape("a_b|c*d"), "a\\_b\\|c\\*d");
        assert_eq!(md_escape("x\ny"), "x y");
        assert_eq!(md_escape("[link](u)"), "\\[link\\](u)");
        assert_eq!(md_escape("+ x"), "\\+ x");
    }

    #[test]
    fn html_escapes_specials() {
        assert_eq!(html_escape("<b>&\"'"), "&lt;b&gt;&amp;&quot;&#39;");
    }

    #[test]
    fn paragraph_line_starting_like_a_list_is_escaped() {
        assert_eq!(md_paragraph("- not a list\n12. nor this"), "\\- not a list\n12\\. nor this");
        assert_eq!(md_paragraph("a\n\n\nb"), "a\nb");
    }

    #[test]
    fn code_fence_outgrows_backticks_inside() {
        let mut s = String::new();
        md_block(&mut s, &Block::Code("a ``` b".into()));
        assert!(s.starts_with("````\n"));
    }

    #[test]
    fn thesis_markers() {
        assert_eq!(Thesis::FigureOnly.cell(), "figure only");
        assert_eq!(Thesis::Value("1901 px²".into()).cell(), "1901 px²");
    }

    #[test]
    fn number_formats() {
        assert_eq!(fmt_num(f64::NAN, 2), "—");
        assert_eq!(fmt_num(1.234, 1), "1.2");
        let m = MeanStd { mean: 1901.0, std: 12.34, n: 3 };
        assert_eq!(fmt_mean_std(&m, 1), "1901.0 ± 12.3 (n = 3)");
        let one = MeanStd { mean: 5.0, std: f64::NAN, n: 1 };
        assert_eq!(fmt_mean_std(&one, 0), "5 (n = 1)");
        assert_eq!(fmt_p(0.0042), "0.0042");
        assert_eq!(fmt_p(1e-9), "< 1e-6");
    }

    /// A step count of one run printed as "28.0", or a mean over runs printed without saying
    /// so, read as a fractional step.
    #[test]
    fn regression_counts_are_integers_or_say_what_they_are_a_mean_of() {
        assert_eq!(fmt_count_mean(28.0, 1), "28");
        assert_eq!(fmt_count_mean(12.333, 3), "12.3 (mean of 3)");
        assert_eq!(fmt_count_mean(12.0, 3), "12.0 (mean of 3)");
        assert_eq!(fmt_count_mean(f64::NAN, 0), "—");
        assert_eq!(fmt_count_mean(f64::NAN, 2), "—");
    }

    #[test]
    fn relative_paths_use_forward_slashes() {
        let files = PlotFiles {
            png: PathBuf::from("/r/out/plots/mse.png"),
            svg: PathBuf::from("/r/out/plots/mse.svg"),
        };
        let f = Figure::from_plot(&files, Path::new("/r/out"), "MSE");
        assert_eq!(f.image, "plots/mse.png");
        assert_eq!(f.svg.as_deref(), Some("plots/mse.svg"));
    }
}
