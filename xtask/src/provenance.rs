//! Where the numbers of `docs/reproduction.md` come from: each decimal
//! number with two significant digits or more must be found, at the
//! precision it is printed with, in the results `cargo xtask reproduce`
//! writes (and `--check` keeps fresh), in the paper or the scenario files
//! (inputs), or in a test (a `tests/` file or a `#[cfg(test)]` module); a
//! number found in none of them has gone stale or was never measured here.
//!
//! The check is the test `every_number_of_reproduction_md_is_generated_or_tested`;
//! [`coverage`] gives the typed counts it decides on.

use std::path::{Path, PathBuf};

/// Where a number was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// `docs/results/` (generated, checked by `reproduce --check`).
    Generated,
    /// The paper or a scenario file.
    Input,
    /// A test's source.
    Test,
}

/// The numbers of a document by where they were found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Coverage {
    /// Found in the generated results.
    pub generated: usize,
    /// Found in the inputs (and not generated).
    pub inputs: usize,
    /// Found in a test only.
    pub tested: usize,
    /// Found nowhere: `(line, number)`.
    pub uncovered: Vec<(usize, String)>,
}

/// The decimal numbers of `text` with at least two significant digits
/// (a one-digit decimal such as 0.5 or 0.1 is a setting, not a result),
/// with their 1-based line numbers.
pub fn numbers(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let b = line.as_bytes();
        let mut i = 0;
        while i < b.len() {
            let boundary = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.');
            if b[i].is_ascii_digit() && boundary {
                let start = i;
                while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                    i += 1;
                }
                let tok = line[start..i].trim_end_matches('.');
                let glued = i < b.len() && b[i].is_ascii_alphabetic();
                let digits = tok.replace('.', "");
                let significant = digits.trim_start_matches('0').len();
                if tok.contains('.') && !glued && significant >= 2 && tok.matches('.').count() == 1
                {
                    out.push((k + 1, tok.to_string()));
                }
            } else {
                i += 1;
            }
        }
    }
    out
}

/// Every decimal number of `text`, as written (signs dropped).
fn corpus_numbers(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
            let tok = text[start..i].trim_end_matches('.');
            if tok.contains('.') {
                out.push(tok.to_string());
            }
        } else {
            i += 1;
        }
    }
    out
}

/// Whether `n` (with `k` decimals) is one of `corpus`, or one of them
/// rounded to `k` decimals.
pub fn found(n: &str, corpus: &[String]) -> bool {
    let k = n.split('.').nth(1).map_or(0, str::len);
    corpus.iter().any(|c| {
        c == n
            || (c.split('.').nth(1).map_or(0, str::len) > k
                && c.parse::<f64>().is_ok_and(|x| format!("{x:.k$}") == n))
    })
}

fn files_under(dir: &Path, keep: &dyn Fn(&Path) -> bool, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            if !p.ends_with("target") {
                files_under(&p, keep, out);
            }
        } else if keep(&p) {
            out.push(p);
        }
    }
}

fn read_numbers(paths: &[PathBuf], test_part: bool) -> Vec<String> {
    let mut out = Vec::new();
    for p in paths {
        let Ok(text) = std::fs::read_to_string(p) else {
            continue;
        };
        let in_tests_dir = p.components().any(|c| c.as_os_str() == "tests");
        let part = match text.find("#[cfg(test)]") {
            _ if !test_part || in_tests_dir => &text[..],
            Some(at) => &text[at..],
            None => "",
        };
        out.extend(corpus_numbers(part));
    }
    out
}

/// The coverage of `doc` under the project `root` (the paper beside it, in
/// `../shared/paper/`).
pub fn coverage(root: &Path, doc: &str) -> Coverage {
    let ext = |e: &'static [&'static str]| {
        move |p: &Path| p.extension().is_some_and(|x| e.iter().any(|e| x == *e))
    };
    let mut generated = Vec::new();
    files_under(
        &root.join("docs/results"),
        &ext(&["md", "csv"]),
        &mut generated,
    );
    let mut inputs = vec![root.join("../shared/paper/aukf-wmr-slip-paper.txt")];
    files_under(
        &root.join("crates/wmr-scenario/scenarios"),
        &ext(&["toml"]),
        &mut inputs,
    );
    files_under(&root.join("xtask/physics"), &ext(&["toml"]), &mut inputs);
    let mut sources = Vec::new();
    for d in ["crates", "tests", "xtask/src"] {
        files_under(&root.join(d), &ext(&["rs", "py"]), &mut sources);
    }
    let corpora = [
        (Source::Generated, read_numbers(&generated, false)),
        (Source::Input, read_numbers(&inputs, false)),
        (Source::Test, read_numbers(&sources, true)),
    ];
    let mut c = Coverage::default();
    for (line, n) in numbers(doc) {
        match corpora.iter().find(|(_, corpus)| found(&n, corpus)) {
            Some((Source::Generated, _)) => c.generated += 1,
            Some((Source::Input, _)) => c.inputs += 1,
            Some((Source::Test, _)) => c.tested += 1,
            None => c.uncovered.push((line, n)),
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paths::project_root;

    #[test]
    fn numbers_are_decimals_of_two_significant_digits() {
        let text = "a 0.0449 m, 2.5 s, 12.3 mm, 1e-9, v2.0.1, x1.5, 0.05, 0.5\nthen 25.6 ± 1.3.";
        let got: Vec<String> = numbers(text).into_iter().map(|n| n.1).collect();
        assert_eq!(got, ["0.0449", "2.5", "12.3", "25.6", "1.3"]);
        assert_eq!(numbers("\n7.64")[0].0, 2);
    }

    #[test]
    fn a_number_is_found_as_printed_or_rounded() {
        let corpus = corpus_numbers("| 0.04431 | 25.61 | 3.7 |");
        assert!(found("0.0443", &corpus));
        assert!(found("25.6", &corpus));
        assert!(found("3.7", &corpus));
        // A stale number: nothing rounds to it.
        assert!(!found("0.0449", &corpus));
        // A coarser corpus number does not vouch for a finer one.
        assert!(!found("3.70", &corpus));
    }

    #[test]
    fn every_number_of_reproduction_md_is_generated_or_tested() {
        let root = project_root();
        let mut docs = vec![root.join("docs/reproduction.md"), root.join("README.md")];
        files_under(
            &root.join("crates"),
            &|p| p.ends_with("README.md"),
            &mut docs,
        );
        for path in docs {
            let doc = std::fs::read_to_string(&path).unwrap();
            let c = coverage(&root, &doc);
            println!(
                "{}: {} numbers generated by `cargo xtask reproduce`, {} inputs (the paper, the scenarios), {} asserted by tests",
                path.display(),
                c.generated,
                c.inputs,
                c.tested
            );
            assert!(
                c.uncovered.is_empty(),
                "numbers of {} found in no result, input or test (line, number): {:?}",
                path.display(),
                c.uncovered
            );
            if path.ends_with("docs/reproduction.md") {
                assert!(c.generated > 100, "{c:?}");
            }
        }
    }
}
