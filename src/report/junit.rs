//! JUnit XML for CI systems that show test reports: `compare --junit` (one test case per metric) and
//! `check --junit` (per friction level: whether it works, and one case per compared metric).
//!
//! The format is the common denominator that GitLab, Jenkins and GitHub's report actions read:
//! `<testsuites>` of `<testsuite>` of `<testcase classname name>`, each with at most one `<failure
//! message type>` (its text holding the numbers) or `<skipped message>`.
//!
//! Not here: deciding what regressed (`compare`, `gate`).

use crate::report::gate::{GateOutcome, GateSpec};

use super::compare::{Report, Row};

/// One test case.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Case {
    pub(crate) classname: String,
    pub(crate) name: String,
    pub(crate) verdict: Verdict,
    /// Shown as the case's output (the numbers behind a pass, too).
    pub(crate) output: String,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Verdict {
    Passed,
    /// A regression: a one-line message and the full text with the numbers.
    Failed {
        message: String,
        text: String,
    },
    /// Not judged, and why.
    Skipped(String),
}

/// A suite of cases.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Suite {
    pub(crate) name: String,
    pub(crate) cases: Vec<Case>,
}

impl Suite {
    pub(crate) fn failures(&self) -> usize {
        self.cases
            .iter()
            .filter(|c| matches!(c.verdict, Verdict::Failed { .. }))
            .count()
    }
    pub(crate) fn skipped(&self) -> usize {
        self.cases
            .iter()
            .filter(|c| matches!(c.verdict, Verdict::Skipped(_)))
            .count()
    }
}

fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            // XML 1.0 allows no other control characters.
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\r' | '\t') => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

/// The XML document for `suites` under a `<testsuites name>`.
pub(crate) fn xml(name: &str, suites: &[Suite]) -> Vec<u8> {
    let tests: usize = suites.iter().map(|s| s.cases.len()).sum();
    let failures: usize = suites.iter().map(Suite::failures).sum();
    let skipped: usize = suites.iter().map(Suite::skipped).sum();
    let mut o = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"{}\" tests=\"{tests}\" \
         failures=\"{failures}\" errors=\"0\" skipped=\"{skipped}\">\n",
        esc(name)
    );
    for s in suites {
        o += &format!(
            "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"{}\">\n",
            esc(&s.name),
            s.cases.len(),
            s.failures(),
            s.skipped()
        );
        for c in &s.cases {
            o += &format!(
                "    <testcase classname=\"{}\" name=\"{}\">\n",
                esc(&c.classname),
                esc(&c.name)
            );
            match &c.verdict {
                Verdict::Passed => {}
                Verdict::Failed { message, text } => {
                    o += &format!(
                        "      <failure message=\"{}\" type=\"regression\">{}</failure>\n",
                        esc(message),
                        esc(text)
                    )
                }
                Verdict::Skipped(why) => {
                    o += &format!("      <skipped message=\"{}\"/>\n", esc(why))
                }
            }
            if !c.output.is_empty() {
                o += &format!("      <system-out>{}</system-out>\n", esc(&c.output));
            }
            o += "    </testcase>\n";
        }
        o += "  </testsuite>\n";
    }
    o += "</testsuites>\n";
    o.into_bytes()
}

/// The numbers of one compared metric, as a line.
fn row_text(r: &Row) -> String {
    format!(
        "{}: base {} (n = {}), candidate {} (n = {}), difference {}, allowed {}; {}: {}; verdict {}",
        r.metric,
        r.base,
        r.base_n,
        r.candidate,
        r.candidate_n,
        r.difference,
        r.allowed,
        r.test,
        r.evidence,
        r.verdict
    )
}

fn metric_case(classname: &str, r: &Row) -> Case {
    let text = row_text(r);
    let verdict = match r.verdict.as_str() {
        "regression" => Verdict::Failed {
            message: format!(
                "{} regressed from {} to {} (allowed {})",
                r.metric, r.base, r.candidate, r.allowed
            ),
            text: text.clone(),
        },
        "ignored" => Verdict::Skipped(format!("{} is not compared (tolerances)", r.metric)),
        _ => Verdict::Passed,
    };
    Case {
        classname: classname.to_string(),
        name: r.metric.clone(),
        verdict,
        output: text,
    }
}

/// `compare`: one case per metric.
pub(crate) fn compare_suite(r: &Report) -> Suite {
    let classname = format!("compare.{}", r.scenario);
    Suite {
        name: format!("compare {} vs {}", r.base, r.candidate),
        cases: r
            .rows
            .iter()
            .map(|row| metric_case(&classname, row))
            .collect(),
    }
}

/// `check`: per level, a case for whether it works and one per compared metric of the levels the
/// baseline tolerates; the levels below it are reported as skipped.
pub(crate) fn gate_suites(spec: &GateSpec, g: &GateOutcome) -> Vec<Suite> {
    let judged = crate::report::gate::tolerated(&g.baseline).map_or(0, |i| i + 1);
    spec.levels
        .iter()
        .enumerate()
        .map(|(i, level)| {
            let classname = format!("check.level_{}", level.name);
            let c = &g.candidate[i];
            let b = &g.baseline[i];
            let numbers = format!(
                "success rate {} (baseline {}, at least {}); median {} {} m (baseline {}, at most {} m)",
                c.success_rate,
                b.success_rate,
                spec.min_success_rate,
                spec.path_error_metric,
                c.median_path_error_m,
                b.median_path_error_m,
                spec.max_path_error_m
            );
            let works = Case {
                classname: classname.clone(),
                name: "works".into(),
                verdict: if i >= judged {
                    Verdict::Skipped(format!(
                        "below the lowest level the baseline tolerates; {numbers}"
                    ))
                } else if c.works {
                    Verdict::Passed
                } else {
                    Verdict::Failed {
                        message: format!("level {} no longer works", level.name),
                        text: numbers.clone(),
                    }
                },
                output: numbers,
            };
            let mut cases = vec![works];
            if let Some((_, report)) = g.reports.iter().find(|(k, _)| *k == i) {
                cases.extend(
                    report
                        .rows
                        .iter()
                        .filter(|r| r.metric == spec.success_metric || r.metric == spec.path_error_metric)
                        .map(|r| metric_case(&classname, r)),
                );
            }
            Suite {
                name: format!("check level {}", level.name),
                cases,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(metric: &str, verdict: &str) -> Row {
        Row {
            metric: metric.into(),
            base: 0.9,
            candidate: 0.4,
            difference: -0.5,
            allowed: 0.1,
            test: "Fisher".into(),
            evidence: "p = 0.01 <&>".into(),
            base_n: 10,
            candidate_n: 10,
            verdict: verdict.into(),
        }
    }

    #[test]
    fn compare_cases_parse_and_carry_their_numbers() {
        let r = Report {
            scenario: "mc\"x".into(),
            base: "a".into(),
            candidate: "b".into(),
            base_trials: 10,
            candidate_trials: 10,
            base_seeds: String::new(),
            candidate_seeds: String::new(),
            rows: vec![
                row("success", "regression"),
                row("duration_s", "ok"),
                row("x", "ignored"),
            ],
        };
        let bytes = xml("compare", &[compare_suite(&r)]);
        let text = String::from_utf8(bytes).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let root = doc.root_element();
        assert_eq!(root.attribute("tests"), Some("3"));
        assert_eq!(root.attribute("failures"), Some("1"));
        assert_eq!(root.attribute("skipped"), Some("1"));
        let cases: Vec<_> = root
            .descendants()
            .filter(|n| n.has_tag_name("testcase"))
            .collect();
        assert_eq!(cases.len(), 3);
        assert_eq!(cases[0].attribute("classname"), Some("compare.mc\"x"));
        let f = cases[0]
            .children()
            .find(|n| n.has_tag_name("failure"))
            .unwrap();
        assert!(f.attribute("message").unwrap().contains("from 0.9 to 0.4"));
        assert!(f.text().unwrap().contains("p = 0.01 <&>"));
        assert!(cases[1].children().all(|n| !n.has_tag_name("failure")));
    }
}
