//! A study's claims as data: `data/studies/NAME/claims.toml` names the
//! study and its sources (`[study]`, each source with its DOI), says what
//! each claim is and, in `[[claim.check]]` entries, what agreeing means in
//! numbers; `reproduce` measures each claim's quantities, and the verdicts
//! come from comparing the two here (the numbers live in the claims file
//! only).

use std::fmt::Write as _;

use anyhow::{Result, bail};

/// A study: its title, what it checks, and the publications its claims
/// come from.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StudyMeta {
    pub(crate) title: String,
    pub(crate) summary: String,
    pub(crate) sources: Vec<Source>,
}

/// A publication a claim comes from.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Source {
    /// How claims name it.
    pub(crate) key: String,
    /// Authors, journal, volume, page (year).
    pub(crate) cite: String,
    pub(crate) doi: String,
}

impl Source {
    /// The citation linked to its DOI, for the reports.
    pub(crate) fn link(&self) -> String {
        format!("[{}](https://doi.org/{})", self.cite, self.doi)
    }
}

/// One claim of a study's claims file.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ClaimDef {
    pub(crate) id: String,
    /// The key of its source (default: the study's first).
    source: Option<String>,
    #[serde(rename = "where")]
    location: String,
    statement: String,
    paper: String,
    test: Option<String>,
    explanation: Option<String>,
    check: Vec<Check>,
}

/// What agreeing means for one measured quantity of a claim.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Check {
    /// The measured quantity (the claim's one value when absent).
    quantity: Option<String>,
    value: Option<f64>,
    values: Option<Vec<f64>>,
    tolerance: Option<f64>,
    at_least: Option<f64>,
    at_most: Option<f64>,
    within: Option<[f64; 2]>,
    unit: Option<String>,
    /// Where the tolerance comes from.
    why: String,
}

/// The quantity a check without `quantity` reads.
pub(crate) const VALUE: &str = "value";

impl Check {
    fn quantity(&self) -> &str {
        self.quantity.as_deref().unwrap_or(VALUE)
    }

    /// Refuses a check that is not exactly one of the four kinds.
    fn validate(&self, id: &str) -> Result<()> {
        let kinds = [
            self.value.is_some() || self.values.is_some(),
            self.at_least.is_some(),
            self.at_most.is_some(),
            self.within.is_some(),
        ];
        let one = kinds.iter().filter(|&&k| k).count() == 1;
        let paired = (self.value.is_some() || self.values.is_some()) == self.tolerance.is_some()
            && !(self.value.is_some() && self.values.is_some());
        if !one || !paired || self.tolerance.is_some_and(|t| !(t >= 0.0)) {
            bail!(
                "claim `{id}`: a check is `value` or `values` with a `tolerance` ≥ 0, `at_least`, `at_most` or \
                 `within = [lo, hi]`, exactly one of them: {self:?}"
            );
        }
        Ok(())
    }

    /// Whether the measured `xs` agree.
    fn holds(&self, xs: &[f64]) -> bool {
        let all = |f: &dyn Fn(f64) -> bool| !xs.is_empty() && xs.iter().all(|&x| f(x));
        match (self.value, &self.values, self.tolerance) {
            (Some(v), _, Some(t)) => all(&|x| (x - v).abs() <= t),
            (_, Some(vs), Some(t)) => vs.len() == xs.len() && xs.iter().zip(vs).all(|(x, v)| (x - v).abs() <= t),
            _ => {
                if let Some(a) = self.at_least {
                    all(&|x| x >= a)
                } else if let Some(a) = self.at_most {
                    all(&|x| x <= a)
                } else if let Some([lo, hi]) = self.within {
                    all(&|x| (lo..=hi).contains(&x))
                } else {
                    false
                }
            }
        }
    }

    /// The tolerance as the report writes it.
    fn describe(&self) -> String {
        let unit = self.unit.as_deref().map(|u| format!(" {u}")).unwrap_or_default();
        let what = match self.quantity.as_deref() {
            Some(q) => format!("{}: ", q.replace('_', " ")),
            None => String::new(),
        };
        let bound = match (self.value, &self.values, self.tolerance) {
            (Some(v), _, Some(0.0)) => format!("= {v}{unit} exactly"),
            (Some(v), _, Some(t)) => format!("{v} ± {t}{unit}"),
            (_, Some(_), Some(t)) => format!("± {t}{unit} each"),
            _ => match (self.at_least, self.at_most, self.within) {
                (Some(a), _, _) => format!("≥ {a}{unit}"),
                (_, Some(a), _) => format!("≤ {a}{unit}"),
                (_, _, Some([lo, hi])) => format!("in [{lo}, {hi}]{unit}"),
                _ => String::new(),
            },
        };
        format!("{what}{bound} ({})", self.why)
    }
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ClaimsFile {
    pub(crate) study: StudyMeta,
    pub(crate) claim: Vec<ClaimDef>,
}

impl ClaimsFile {
    /// The source a claim comes from.
    fn source_of(&self, d: &ClaimDef) -> &Source {
        d.source
            .as_ref()
            .and_then(|k| self.study.sources.iter().find(|s| &s.key == k))
            .unwrap_or(&self.study.sources[0])
    }

    /// Reads and checks a claims file's text.
    pub(crate) fn parse(text: &str) -> Result<ClaimsFile> {
        let f: ClaimsFile = toml::from_str(text)?;
        if f.study.sources.is_empty() {
            bail!("[study] lists no sources");
        }
        for s in &f.study.sources {
            if !s.doi.starts_with("10.") {
                bail!("source `{}`: `{}` is not a DOI (10.…)", s.key, s.doi);
            }
        }
        let mut ids: Vec<&str> = f.claim.iter().map(|c| c.id.as_str()).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            bail!("claim `{}` is listed twice", w[0]);
        }
        for d in &f.claim {
            if let Some(k) = &d.source
                && !f.study.sources.iter().any(|s| &s.key == k)
            {
                bail!("claim `{}`: source `{k}` is not among [study] sources", d.id);
            }
            if d.check.is_empty() {
                bail!("claim `{}` has no [[claim.check]]", d.id);
            }
            for c in &d.check {
                c.validate(&d.id)?;
            }
        }
        Ok(f)
    }
}

/// A claim as computed: what the report shows, and the measured quantities
/// its checks read.
pub(crate) struct Claim {
    pub(crate) id: &'static str,
    pub(crate) ours: String,
    pub(crate) measured: Vec<(&'static str, Vec<f64>)>,
}

/// The claims table in claims-file order, what `--check` objects to, and
/// the claims that disagree.
pub(crate) fn claims_table<'d>(defs: &'d ClaimsFile, claims: &[Claim]) -> (String, Vec<String>, Vec<&'d str>) {
    let mut problems = Vec::new();
    for c in claims {
        if !defs.claim.iter().any(|d| d.id == c.id) {
            problems.push(format!(
                "claim `{}` is computed but not listed in the study's claims.toml",
                c.id
            ));
        }
    }
    let mut md = String::from(
        "| claim | source | where | statement | paper | hertzchain | tolerance | verdict |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut disagree = Vec::new();
    for d in &defs.claim {
        let Some(c) = claims.iter().find(|c| c.id == d.id) else {
            problems.push(format!("claim `{}` of the study's claims.toml is not computed", d.id));
            continue;
        };
        let mut ok = true;
        for check in &d.check {
            match c.measured.iter().find(|(q, _)| *q == check.quantity()) {
                Some((_, xs)) => ok &= check.holds(xs),
                None => {
                    problems.push(format!(
                        "claim `{}`: its check of `{}` has nothing measured",
                        d.id,
                        check.quantity()
                    ));
                    ok = false;
                }
            }
        }
        let verdict = match (ok, &d.explanation) {
            (true, _) => "agrees".to_string(),
            (false, Some(_)) => {
                disagree.push(d.id.as_str());
                format!("**disagrees** (explained [below](#{}))", d.id)
            }
            (false, None) => {
                disagree.push(d.id.as_str());
                problems.push(format!(
                    "claim `{}` disagrees ({}) and has no explanation",
                    d.id, c.ours
                ));
                "**disagrees** (unexplained)".to_string()
            }
        };
        let tested = d.test.as_deref().map(|t| format!(" Test: `{t}`.")).unwrap_or_default();
        let tolerance = d.check.iter().map(Check::describe).collect::<Vec<_>>().join("; ");
        let _ = writeln!(
            md,
            "| {} | {} | {} | {}{tested} | {} | {} | {tolerance} | {verdict} |",
            d.id,
            defs.source_of(d).link(),
            d.location,
            d.statement,
            d.paper,
            c.ours
        );
    }
    (md, problems, disagree)
}

/// The explanations of the claims that have one, for the report.
pub(crate) fn explanations(defs: &ClaimsFile) -> impl Iterator<Item = (&str, &str)> {
    defs.claim
        .iter()
        .filter_map(|d| d.explanation.as_deref().map(|e| (d.id.as_str(), e)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const TWO: &str = r#"
[study]
title = "t"
summary = "s"
sources = [{ key = "p", cite = "A, J. 1, 2 (2000)", doi = "10.1/x" }]

[[claim]]
id = "a"
where = "Eq. 1"
statement = "s"
paper = "1"
[[claim.check]]
value = 1.0
tolerance = 0.1
why = "w"

[[claim]]
id = "b"
where = "Fig. 2"
statement = "s"
paper = "2"
explanation = "why"
[[claim.check]]
quantity = "x"
at_most = 2.0
why = "w"
"#;

    fn claim(id: &'static str, q: &'static str, x: f64) -> Claim {
        Claim {
            id,
            ours: "x".into(),
            measured: vec![(q, vec![x])],
        }
    }

    #[test]
    fn check_passes_agreements_and_explained_disagreements() {
        let defs = ClaimsFile::parse(TWO).unwrap();
        let (table, problems, disagree) = claims_table(&defs, &[claim("a", VALUE, 1.05), claim("b", "x", 3.0)]);
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(disagree, ["b"]);
        assert!(table.contains("| a |") && table.contains("explained"));
        assert!(table.contains("1 ± 0.1") && table.contains("x: ≤ 2"), "{table}");
    }

    #[test]
    fn check_objects_to_unexplained_missing_unlisted_and_unmeasured_claims() {
        let defs = ClaimsFile::parse(TWO).unwrap();
        let (_, p, _) = claims_table(&defs, &[claim("a", VALUE, 1.2), claim("b", "x", 1.0)]);
        assert!(p.len() == 1 && p[0].contains("`a` disagrees"), "{p:?}");
        let (_, p, _) = claims_table(&defs, &[claim("a", VALUE, 1.0)]);
        assert!(
            p.len() == 1 && p[0].contains("`b` of the study's claims.toml is not computed"),
            "{p:?}"
        );
        let (_, p, _) = claims_table(
            &defs,
            &[claim("a", VALUE, 1.0), claim("b", "x", 1.0), claim("c", VALUE, 1.0)],
        );
        assert!(p.len() == 1 && p[0].contains("`c` is computed but not listed"), "{p:?}");
        let (_, p, _) = claims_table(&defs, &[claim("a", "y", 1.0), claim("b", "x", 1.0)]);
        assert!(
            p.iter().any(|p| p.contains("check of `value` has nothing measured")),
            "{p:?}"
        );
    }

    #[test]
    fn checks_of_each_kind() {
        let check = |toml: &str| -> Check { toml::from_str(&format!("{toml}\nwhy = \"w\"")).unwrap() };
        let c = check("values = [1.0, 2.0]\ntolerance = 0.01");
        assert!(c.holds(&[1.0, 2.005]) && !c.holds(&[1.0, 2.02]) && !c.holds(&[1.0]));
        let c = check("within = [1.5, 2.5]");
        assert!(c.holds(&[1.5]) && !c.holds(&[2.6]) && !c.holds(&[f64::NAN]) && !c.holds(&[]));
        let c = check("at_least = 0.95");
        assert!(c.holds(&[0.95, 1.0]) && !c.holds(&[0.9]));
        let c = check("value = 0.03\ntolerance = 0.001");
        assert!(c.holds(&[0.03, 0.0305]) && !c.holds(&[0.03, 0.04]));
        for bad in [
            "value = 1.0",
            "at_least = 1.0\nat_most = 2.0",
            "tolerance = 0.1\nat_most = 2.0",
        ] {
            assert!(check(bad).validate("z").is_err(), "{bad}");
        }
    }

    #[test]
    fn every_studys_claims_file_parses_with_three_claims_or_more() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let mut studies = 0;
        for e in std::fs::read_dir(root.join("data/studies")).unwrap() {
            let path = e.unwrap().path().join("claims.toml");
            if path.exists() {
                let d = ClaimsFile::parse(&std::fs::read_to_string(&path).unwrap())
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(d.claim.len() >= 3, "{}", path.display());
                studies += 1;
            }
        }
        assert!(studies >= 1);
    }

    #[test]
    fn the_guides_claims_file_example_parses() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let guide = std::fs::read_to_string(root.join("docs/studies.md")).unwrap();
        let block = guide
            .split("```toml claims\n")
            .nth(1)
            .and_then(|rest| rest.split("\n```").next())
            .expect("docs/studies.md has a ```toml claims block");
        let f = ClaimsFile::parse(block).unwrap_or_else(|e| panic!("docs/studies.md: {e}\n{block}"));
        assert_eq!(f.claim.len(), 1);
    }

    #[test]
    fn a_claims_file_with_a_repeated_id_or_an_unknown_source_is_refused() {
        let twice = TWO.replace("id = \"b\"", "id = \"a\"");
        assert!(
            ClaimsFile::parse(&twice)
                .unwrap_err()
                .to_string()
                .contains("listed twice")
        );
        let unknown = TWO.replace("id = \"b\"", "id = \"b\"\nsource = \"q\"");
        assert!(
            ClaimsFile::parse(&unknown)
                .unwrap_err()
                .to_string()
                .contains("source `q`")
        );
        let table = claims_table(
            &ClaimsFile::parse(TWO).unwrap(),
            &[claim("a", VALUE, 1.0), claim("b", "x", 1.0)],
        )
        .0;
        assert!(table.contains("[A, J. 1, 2 (2000)](https://doi.org/10.1/x)"), "{table}");
    }
}
