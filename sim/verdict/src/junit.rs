//! The verdict as JUnit XML: one `<testsuite>` per run, one `<testcase>` per (run, check), a `<failure>` with the
//! failing seeds where it failed: the format CI systems (GitLab, Jenkins, GitHub's test reporters) show.

use std::fmt::Write as _;

use quick_xml::escape::escape;

use crate::verdict::Verdict;

pub fn junit_xml(v: &Verdict, suite: &str) -> String {
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        s,
        "<testsuites name=\"{}\" tests=\"{}\" failures=\"{}\">",
        escape(suite),
        v.checks,
        v.failed
    );
    let mut runs: Vec<&str> = Vec::new();
    for r in &v.results {
        if !runs.contains(&r.run.as_str()) {
            runs.push(&r.run);
        }
    }
    for run in runs {
        let cases: Vec<_> = v.results.iter().filter(|r| r.run == run).collect();
        let _ = writeln!(
            s,
            "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\">",
            escape(run),
            cases.len(),
            cases.iter().filter(|r| !r.passed).count()
        );
        for r in cases {
            let _ = write!(
                s,
                "    <testcase classname=\"{}.{}\" name=\"{}\"",
                escape(suite),
                escape(run),
                escape(&r.check)
            );
            if r.passed {
                s.push_str("/>\n");
            } else {
                let m = r.message();
                let _ = writeln!(
                    s,
                    ">\n      <failure message=\"{}\" type=\"check\">{}</failure>\n    </testcase>",
                    escape(&m),
                    escape(&m)
                );
            }
        }
        s.push_str("  </testsuite>\n");
    }
    s.push_str("</testsuites>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::Checks;
    use crate::verdict::RunGroup;

    #[test]
    fn one_case_per_run_and_check_and_it_parses() {
        let known: Vec<String> = ["collisions", "fusion_time_s"].map(String::from).to_vec();
        let c = Checks::parse(
            &toml::from_str("collisions = \"== 0\"\nfusion_time_s = \"<= 120\"").unwrap(),
            &known,
        )
        .unwrap();
        let runs = [
            RunGroup {
                name: "ground_truth".into(),
                seeds: vec![(0, serde_json::json!({"collisions": 0, "fusion_time_s": 91}))],
            },
            RunGroup {
                name: "camera_fog".into(),
                seeds: vec![(
                    0,
                    serde_json::json!({"collisions": 0, "fusion_time_s": 137}),
                )],
            },
        ];
        let x = junit_xml(
            &Verdict::evaluate(&c, &runs),
            "swarmtwin validate <site & co>",
        );
        let mut reader = quick_xml::Reader::from_str(&x);
        let (mut cases, mut failures) = (0, 0);
        loop {
            match reader.read_event().expect("well-formed XML") {
                quick_xml::events::Event::Eof => break,
                quick_xml::events::Event::Start(e) | quick_xml::events::Event::Empty(e) => {
                    match e.name().as_ref() {
                        "testcase" => cases += 1,
                        "failure" => failures += 1,
                        _ => {}
                    }
                }
                _ => {}
            }
        }
        assert_eq!((cases, failures), (4, 1), "{x}");
        assert!(
            x.contains("name=\"fusion_time_s &lt;= 120\"") && x.contains("seed 0: 137.0000"),
            "{x}"
        );
    }
}
