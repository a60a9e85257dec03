//! A page that links pages: the paper job's `index.html` — its table, its figures and, for each
//! batch, a viewer of its worst trial. Self-contained like the viewer (style inline, no script, no
//! network); every link is relative, so the folder can be moved or served as it is.
//!
//! Hooks a test reads: each batch is `<tr class="batch" data-batch=… data-trial=…>` (`data-trial`
//! empty when no trial ran) and its viewer link `<a class="viewer">`; each figure link is
//! `<a class="figure">`.
//!
//! Not here: what the pages hold (`report::paper` gathers it; `view::page` draws a trial).

/// A relative link and its text.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Link {
    pub(crate) href: String,
    pub(crate) text: String,
}

/// One batch's line.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BatchEntry {
    /// Its folder relative to the page (`hexagon_open_loop`, `calibrated_robot/…`).
    pub(crate) batch: String,
    pub(crate) robot: String,
    pub(crate) policy: String,
    /// e.g. "18/30 succeeded".
    pub(crate) summary: String,
    /// The worst trial: its index, why it is the worst, its viewer and trajectory links.
    pub(crate) worst: Option<WorstEntry>,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct WorstEntry {
    pub(crate) trial: usize,
    pub(crate) why: String,
    pub(crate) viewer: Link,
    pub(crate) trajectory: Link,
    /// The command that replays it.
    pub(crate) replay: String,
}

/// What the index shows.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct IndexPage {
    pub(crate) title: String,
    /// Paragraphs above everything (plain text).
    pub(crate) intro: Vec<String>,
    pub(crate) table_header: Vec<String>,
    pub(crate) table_lines: Vec<Vec<String>>,
    /// Lines under the table (plain text).
    pub(crate) table_notes: Vec<String>,
    /// The table's own files.
    pub(crate) table_files: Vec<Link>,
    pub(crate) figures: Vec<Link>,
    /// How the worst trial is chosen.
    pub(crate) worst_rule: String,
    pub(crate) batches: Vec<BatchEntry>,
}

use super::escape_html as esc;

fn link(l: &Link, class: &str) -> String {
    format!(
        "<a class=\"{class}\" href=\"{}\">{}</a>",
        esc(&l.href),
        esc(&l.text)
    )
}

/// The page's bytes.
pub(crate) fn index_page(p: &IndexPage) -> Vec<u8> {
    let mut h = String::new();
    h.push_str(&format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n\
         <style>\n{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        esc(&p.title),
        esc(&p.title)
    ));
    for para in &p.intro {
        h.push_str(&format!("<p>{}</p>\n", esc(para)));
    }
    h.push_str(
        "<h2>The paper's figures beside the harness's</h2>\n<table id=\"figures-table\">\n<tr>",
    );
    for c in &p.table_header {
        h.push_str(&format!("<th>{}</th>", esc(c)));
    }
    h.push_str("</tr>\n");
    for l in &p.table_lines {
        h.push_str("<tr>");
        for c in l {
            h.push_str(&format!("<td>{}</td>", esc(c)));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    for n in &p.table_notes {
        h.push_str(&format!("<p class=\"note\">{}</p>\n", esc(n)));
    }
    if !p.table_files.is_empty() {
        let files: Vec<String> = p
            .table_files
            .iter()
            .map(|l| link(l, "table-file"))
            .collect();
        h.push_str(&format!("<p>The same table: {}.</p>\n", files.join(", ")));
    }
    h.push_str("<h2>Worst trial of each batch</h2>\n");
    h.push_str(&format!(
        "<p>The worst trial is, {}.</p>\n",
        esc(&p.worst_rule)
    ));
    h.push_str(
        "<table id=\"batches\">\n<tr><th>batch</th><th>robot</th><th>policy</th><th>trials</th>\
         <th>worst trial</th><th>why</th><th>viewer</th><th>replay</th></tr>\n",
    );
    for b in &p.batches {
        let trial = b
            .worst
            .as_ref()
            .map_or(String::new(), |w| w.trial.to_string());
        h.push_str(&format!(
            "<tr class=\"batch\" data-batch=\"{}\" data-trial=\"{trial}\"><td><a class=\"batch-file\" \
             href=\"{}/trials.csv\">{}</a></td><td>{}</td><td>{}</td><td>{}</td>",
            esc(&b.batch),
            esc(&b.batch),
            esc(&b.batch),
            esc(&b.robot),
            esc(&b.policy),
            esc(&b.summary)
        ));
        match &b.worst {
            Some(w) => h.push_str(&format!(
                "<td>{}</td><td>{}</td><td>{} ({})</td><td><code>{}</code></td></tr>\n",
                w.trial,
                esc(&w.why),
                link(&w.viewer, "viewer"),
                link(&w.trajectory, "trajectory"),
                esc(&w.replay)
            )),
            None => h.push_str("<td>—</td><td>no trial ran</td><td>—</td><td>—</td></tr>\n"),
        }
    }
    h.push_str("</table>\n<h2>Figures</h2>\n");
    if p.figures.is_empty() {
        h.push_str("<p>No figures were drawn (<code>--no-figures</code>).</p>\n");
    } else {
        h.push_str("<div id=\"figure-list\">\n");
        for f in &p.figures {
            h.push_str(&format!(
                "<figure><a class=\"figure\" href=\"{}\"><img src=\"{}\" alt=\"{}\"></a>\
                 <figcaption>{}</figcaption></figure>\n",
                esc(&f.href),
                esc(&f.href),
                esc(&f.text),
                esc(&f.text)
            ));
        }
        h.push_str("</div>\n");
    }
    h.push_str("</body>\n</html>\n");
    h.into_bytes()
}

const STYLE: &str = "body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
code { font-size: 12px; }
.note { color: #555; }
#figure-list { display: flex; flex-wrap: wrap; gap: 1em; }
figure { margin: 0; width: 320px; }
figure img { width: 320px; border: 1px solid #ddd; }
figcaption { font-size: 12px; }
";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_index_escapes_its_text_and_marks_each_batch() {
        let p = IndexPage {
            title: "a<b".into(),
            intro: vec!["x & y".into()],
            table_header: vec!["h".into()],
            table_lines: vec![vec!["<td>".into()]],
            table_notes: vec![],
            table_files: vec![],
            figures: vec![Link {
                href: "figures/f.svg".into(),
                text: "F\"".into(),
            }],
            worst_rule: "r".into(),
            batches: vec![
                BatchEntry {
                    batch: "e".into(),
                    robot: "r".into(),
                    policy: "search".into(),
                    summary: "1/2".into(),
                    worst: Some(WorstEntry {
                        trial: 3,
                        why: "w".into(),
                        viewer: Link {
                            href: "view/e.html".into(),
                            text: "v".into(),
                        },
                        trajectory: Link {
                            href: "view/e.csv".into(),
                            text: "t".into(),
                        },
                        replay: "cmd".into(),
                    }),
                },
                BatchEntry {
                    batch: "f".into(),
                    robot: "r".into(),
                    policy: "paper".into(),
                    summary: "0/0".into(),
                    worst: None,
                },
            ],
        };
        let h = String::from_utf8(index_page(&p)).unwrap();
        assert!(h.contains("<title>a&lt;b</title>") && h.contains("x &amp; y"));
        assert!(h.contains("<td>&lt;td&gt;</td>") && h.contains("alt=\"F&quot;\""));
        assert!(h.contains("data-batch=\"e\" data-trial=\"3\""));
        assert!(h.contains("data-batch=\"f\" data-trial=\"\""));
        assert!(h.contains("<a class=\"viewer\" href=\"view/e.html\">"));
        assert!(!h.contains("<script") && !h.contains("http"), "{h}");
    }
}
