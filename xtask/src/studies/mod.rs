//! `cargo xtask reproduce --study NAME|all [--quick] [--check]`: the field's
//! canonical studies of 1D granular chains, each a claims file
//! (`data/studies/NAME/claims.toml`: its sources with DOIs, and per claim
//! the stated value or law with its tolerance and why) and one function
//! here that runs the scenes and measures each claim. The study's
//! directory gets the scenes it ran (`scenes/`), `REPORT.md` (the claims
//! table, the explained disagreements, the figures) and the figures; the
//! verdicts come from `crate::claims`. Predictions derived from a law are
//! computed here in closed form or by an independent quadrature, never by
//! a second hertzchain run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde_json::Value;

use crate::claims::{Claim, ClaimsFile, claims_table, explanations};
use crate::reproduce::Bin;

mod collisions;
mod decorated;
mod gravity;
mod nesterenko;
mod precompressed;
mod restitution;
mod shock;
mod striker;
mod tapered;
mod wall;

/// The Doney–Sen reproduction, which `crate::reproduce` runs.
pub(crate) const DONEY_SEN: &str = "doney-sen-2005";

/// A study: its directory's name and what measures its claims.
struct Study {
    name: &'static str,
    run: fn(&Ctx) -> Result<Outcome>,
}

const STUDIES: &[Study] = &[
    Study {
        name: "decorated-tapered-chains",
        run: decorated::run,
    },
    Study {
        name: "dissipative-shock",
        run: shock::run,
    },
    Study {
        name: "gravity-column",
        run: gravity::run,
    },
    Study {
        name: "nesterenko-solitary-wave",
        run: nesterenko::run,
    },
    Study {
        name: "precompressed-chains",
        run: precompressed::run,
    },
    Study {
        name: "solitary-wave-collisions",
        run: collisions::run,
    },
    Study {
        name: "solitary-wave-trains",
        run: striker::run,
    },
    Study {
        name: "tapered-chains",
        run: tapered::run,
    },
    Study {
        name: "viscoelastic-restitution",
        run: restitution::run,
    },
    Study {
        name: "wall-reflection",
        run: wall::run,
    },
];

/// Every study's name, Doney–Sen first.
pub(crate) fn names() -> Vec<&'static str> {
    std::iter::once(DONEY_SEN)
        .chain(STUDIES.iter().map(|s| s.name))
        .collect()
}

/// What a study's function has to work with.
pub(crate) struct Ctx {
    bin: Bin,
    scenes: PathBuf,
    /// Fewer and shorter runs (CI): the same code paths.
    pub(crate) quick: bool,
}

impl Ctx {
    /// Writes a scene into the study's `scenes/` and returns its path.
    pub(crate) fn scene(&self, name: &str, text: &str) -> Result<String> {
        let path = self.scenes.join(format!("{name}.toml"));
        std::fs::write(&path, text).with_context(|| format!("write {}", path.display()))?;
        Ok(path.to_string_lossy().into_owned())
    }

    /// `hertzchain run --scene SCENE ARGS --format json`.
    pub(crate) fn run(&self, scene: &str, args: &[&str]) -> Result<Value> {
        let mut a = vec!["run", "--scene", scene];
        a.extend_from_slice(args);
        a.extend(["--format", "json"]);
        Ok(serde_json::from_str(&self.bin.run(&a)?)?)
    }

    /// Any hertzchain command (plots).
    pub(crate) fn hertzchain(&self, args: &[&str]) -> Result<String> {
        self.bin.run(args)
    }

    /// A path in the study's directory.
    pub(crate) fn p(&self, name: &str) -> String {
        self.bin.p(name)
    }

    /// Runs the scene at `path` with a series of every grain into `csv`
    /// and the `extra` flags.
    pub(crate) fn series_all(&self, path: &str, csv: &str, extra: &[&str]) -> Result<()> {
        let mut args = vec!["--series", csv, "--grains-out", "all"];
        args.extend_from_slice(extra);
        self.run(path, &args).map(drop)
    }

    /// `hertzchain plot spacetime` of the series `csv` into the study's
    /// `name`, with its caption among the report's figures.
    pub(crate) fn spacetime(
        &self,
        out: &mut Outcome,
        csv: &str,
        name: &str,
        quantity: &str,
        caption: &str,
    ) -> Result<()> {
        self.hertzchain(&[
            "plot",
            "spacetime",
            "--input",
            csv,
            "--out",
            &self.p(name),
            "--quantity",
            quantity,
        ])?;
        out.figures.push((name.into(), caption.into()));
        Ok(())
    }
}

/// The sources as one table cell, each linked to its DOI.
fn sources_cell(defs: &ClaimsFile) -> String {
    defs.study
        .sources
        .iter()
        .map(|s| s.link())
        .collect::<Vec<_>>()
        .join("; ")
}

/// What a study measured: its claims, a paragraph or table of evidence,
/// and its figures (file name in the study's directory, caption).
#[derive(Default)]
pub(crate) struct Outcome {
    pub(crate) claims: Vec<Claim>,
    pub(crate) evidence: String,
    pub(crate) figures: Vec<(String, String)>,
}

impl Outcome {
    pub(crate) fn claim(&mut self, id: &'static str, ours: String, measured: &[(&'static str, &[f64])]) {
        self.claims.push(Claim {
            id,
            ours,
            measured: measured.iter().map(|&(q, x)| (q, x.to_vec())).collect(),
        });
    }
}

/// A JSON number.
pub(crate) fn num(v: &Value, path: &[&str]) -> Result<f64> {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64().with_context(|| format!("no `{}` in {v}", path.join(".")))
}

/// The report of one study: what `--check` objects to, and one line for
/// the index.
struct Verdicts {
    problems: Vec<String>,
    line: String,
}

/// Writes a study's `REPORT.md`: title, how it was made, the claims table,
/// the explained disagreements, the evidence, the figures (with their SVG
/// where one was written).
#[allow(clippy::too_many_arguments)]
pub(crate) fn write_report(
    out: &Path,
    defs: &ClaimsFile,
    made: &str,
    table: &str,
    disagree: &[&str],
    evidence: &str,
    figures: &[(String, String)],
    footer: &str,
) -> Result<()> {
    let mut md = format!("# {}\n\n{}\n\n", defs.study.title, defs.study.summary.trim());
    md.push_str("Sources: ");
    md.push_str(&sources_cell(defs));
    writeln!(md, ".\n\n{made}\n")?;
    md.push_str(table);
    md.push_str("\n## Disagreements\n\n");
    for &id in disagree {
        match explanations(defs).find(|&(e, _)| e == id) {
            Some((_, explanation)) => writeln!(md, "### {id}\n\n{}\n", explanation.trim())?,
            None => writeln!(md, "### {id}\n\nUnexplained.\n")?,
        }
    }
    if disagree.is_empty() {
        md.push_str("None: every claim agrees.\n\n");
    }
    if !evidence.is_empty() {
        md.push_str("## Evidence\n\n");
        md.push_str(evidence);
        md.push('\n');
    }
    md.push_str("## Figures\n\n");
    for (name, caption) in figures {
        let svg = name.replace(".png", ".svg");
        if svg != *name && out.join(&svg).exists() {
            writeln!(md, "### {caption}\n\n![{caption}]({name})\n\n(also as [SVG]({svg}))\n")?;
        } else {
            writeln!(md, "### {caption}\n\n![{caption}]({name})\n")?;
        }
    }
    md.push_str(footer);
    std::fs::write(out.join("REPORT.md"), md)?;
    Ok(())
}

/// Runs one study into `out` with the binary at `bin`.
fn run_study(root: &Path, study: &Study, bin: &Path, quick: bool) -> Result<Verdicts> {
    let dir = root.join("data/studies").join(study.name);
    let defs = ClaimsFile::parse(&std::fs::read_to_string(dir.join("claims.toml"))?)
        .with_context(|| format!("data/studies/{}/claims.toml", study.name))?;
    let out = if quick {
        root.join("target/studies-quick").join(study.name)
    } else {
        dir
    };
    let scenes = out.join("scenes");
    std::fs::create_dir_all(&scenes)?;
    let ctx = Ctx {
        bin: Bin {
            path: bin.to_path_buf(),
            out: out.clone(),
        },
        scenes,
        quick,
    };
    let t0 = Instant::now();
    let outcome = (study.run)(&ctx).with_context(|| format!("study {}", study.name))?;
    let wall = t0.elapsed().as_secs_f64();
    let (table, problems, disagree) = claims_table(&defs, &outcome.claims);
    let made = format!(
        "Generated by `cargo xtask reproduce --study {}{}` in {wall:.1} s (after the build) on {} threads; \
         the scenes it ran are in [`scenes/`](scenes/), the claims and their tolerances (with why) in \
         [`claims.toml`](claims.toml).",
        study.name,
        if quick { " --quick" } else { "" },
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    write_report(
        &out,
        &defs,
        &made,
        &table,
        &disagree,
        &outcome.evidence,
        &outcome.figures,
        "",
    )?;
    let explained = disagree.len() - problems.iter().filter(|p| p.contains("no explanation")).count();
    println!(
        "{}: {} claims ({} agree, {} disagree, {explained} explained) in {wall:.1} s; wrote {}",
        study.name,
        defs.claim.len(),
        defs.claim.len() - disagree.len(),
        disagree.len(),
        out.join("REPORT.md").display()
    );
    let line = format!(
        "| [{}]({}/REPORT.md) | {} | {} | {} | {} | {} | {wall:.0} s |",
        defs.study.title,
        study.name,
        sources_cell(&defs),
        defs.claim.len(),
        defs.claim.len() - disagree.len(),
        explained,
        disagree.len() - explained,
    );
    Ok(Verdicts { problems, line })
}

/// The index line of the Doney–Sen reproduction, from its report.
fn doney_sen_line(root: &Path) -> Result<String> {
    let dir = root.join("data/studies").join(DONEY_SEN);
    let defs = ClaimsFile::parse(&std::fs::read_to_string(dir.join("claims.toml"))?)?;
    let report = std::fs::read_to_string(dir.join("REPORT.md")).unwrap_or_default();
    let agree = report.matches("| agrees |").count();
    let explained = report.matches("(explained [below]").count();
    let wall = report
        .lines()
        .find(|l| l.starts_with("Generated by"))
        .and_then(|l| l.split(" in ").nth(1))
        .and_then(|s| s.split(" s ").next())
        .and_then(|s| s.parse::<f64>().ok())
        .map_or(String::from("–"), |w| format!("{w:.0} s"));
    Ok(format!(
        "| [{}]({DONEY_SEN}/REPORT.md) | {} | {} | {agree} | {explained} | {} | {wall} |",
        defs.study.title,
        sources_cell(&defs),
        defs.claim.len(),
        defs.claim.len() - agree - explained,
    ))
}

/// `reproduce --study WHICH`: one study by name, or `all` (Doney–Sen
/// included); a full run of all also rewrites `data/studies/README.md`.
pub(crate) fn reproduce(root: &Path, which: &str, quick: bool, check: bool) -> Result<()> {
    let selected: Vec<&str> = if which == "all" {
        names()
    } else if names().contains(&which) {
        vec![which]
    } else {
        bail!(
            "--study {which}: no such study; the studies are all, {}",
            names().join(", ")
        );
    };
    // The binary first: the wall time is the studies', not the build's.
    let bin = build(root, quick)?;
    let t0 = Instant::now();
    let mut failed = Vec::new();
    if selected.contains(&DONEY_SEN)
        && let Err(e) = crate::reproduce::reproduce(root, quick, check)
    {
        failed.push(format!("{DONEY_SEN}: {e:#}"));
    }
    let mut lines = Vec::new();
    let studies: Vec<&Study> = STUDIES.iter().filter(|s| selected.contains(&s.name)).collect();
    if !studies.is_empty() {
        for s in studies {
            match run_study(root, s, &bin, quick) {
                Ok(v) => {
                    if !v.problems.is_empty() {
                        failed.push(format!("{}:\n    {}", s.name, v.problems.join("\n    ")));
                    }
                    lines.push(v.line);
                }
                Err(e) => failed.push(format!("{}: {e:#}", s.name)),
            }
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    if which == "all" && !quick && failed.is_empty() {
        write_index(root, &lines, wall)?;
    }
    println!("{} studies in {wall:.1} s", selected.len());
    if !failed.is_empty() {
        let msg = failed.join("\n  ");
        if check {
            bail!("reproduce --check:\n  {msg}");
        }
        eprintln!("warning:\n  {msg}");
    }
    Ok(())
}

/// Builds the hertzchain binary: release for the committed reports, the
/// test profile (dev at opt-level 3, what the tests built) for `--quick`.
pub(crate) fn build(root: &Path, quick: bool) -> Result<PathBuf> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Command::new(cargo);
    build.current_dir(root).args(["build", "-q", "-p", "hertzchain-cli"]);
    if !quick {
        build.arg("--release");
    }
    if !build.status()?.success() {
        bail!("building hertzchain failed");
    }
    Ok(root.join(if quick {
        "target/debug/hertzchain"
    } else {
        "target/release/hertzchain"
    }))
}

/// `data/studies/README.md`: one row per study.
fn write_index(root: &Path, lines: &[String], wall: f64) -> Result<()> {
    let mut md = String::from(
        "# The studies hertzchain reproduces\n\n\
         Each directory holds a study's claims (`claims.toml`: per claim the source with its DOI, where \
         it is stated, the stated value or the law it follows from, the tolerance and why), the scenes it \
         ran, its `REPORT.md` and figures. `cargo xtask reproduce --study NAME` regenerates one, \
         `--study all` every one, and `--check` fails on a disagreement its report does not explain \
         ([docs/studies.md](../../docs/studies.md) says how to add one).\n\n\
         | study | sources | claims | agree | disagree (explained) | disagree (unexplained) | wall time |\n\
         |---|---|---|---|---|---|---|\n",
    );
    md.push_str(&doney_sen_line(root)?);
    md.push('\n');
    for l in lines {
        md.push_str(l);
        md.push('\n');
    }
    writeln!(
        md,
        "\nGenerated by `cargo xtask reproduce --study all` in {wall:.0} s after the build on {} threads.",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    )?;
    std::fs::write(root.join("data/studies/README.md"), md)?;
    Ok(())
}

/// The force peaks (time, force) above `floor` at `contact`, each refined
/// by the parabola through its sample and the two beside it.
pub(crate) fn force_peaks(s: &Series, contact: usize, floor: f64) -> Result<Vec<(f64, f64)>> {
    let (t, f) = (s.col("t_us")?, s.col(&format!("force_kn_c{contact}"))?);
    let mut out = Vec::new();
    for w in s.rows.windows(3) {
        let (a, b, c) = (w[0][f], w[1][f], w[2][f]);
        if b > a && b >= c && b > floor {
            let h = w[1][t] - w[0][t];
            let denom = a - 2.0 * b + c;
            let x = if denom < 0.0 { 0.5 * (a - c) / denom } else { 0.0 };
            out.push((w[1][t] + x * h, b - 0.25 * (a - c) * x));
        }
    }
    Ok(out)
}

/// Least-squares slope of y against x.
pub(crate) fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// A `run --series` CSV.
pub(crate) struct Series {
    header: Vec<String>,
    pub(crate) rows: Vec<Vec<f64>>,
}

impl Series {
    pub(crate) fn read(path: &str) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("read {path}"))?;
        let mut lines = text.lines();
        let header = lines
            .next()
            .context("empty series")?
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines
            .map(|l| {
                l.split(',')
                    .map(|x| x.parse::<f64>().map_err(Into::into))
                    .collect::<Result<Vec<f64>>>()
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Series { header, rows })
    }

    /// The index of a column.
    pub(crate) fn col(&self, name: &str) -> Result<usize> {
        self.header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("no column {name}"))
    }

    /// A column's values.
    pub(crate) fn column(&self, name: &str) -> Result<Vec<f64>> {
        let k = self.col(name)?;
        Ok(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// The smallest and largest of `xs`.
pub(crate) fn range(xs: &[f64]) -> (f64, f64) {
    xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
        (lo.min(x), hi.max(x))
    })
}

/// `xs` as the reports write them: each with `digits` decimals (or, with
/// `exp`, in exponent notation), comma-separated.
pub(crate) fn list(xs: &[f64], digits: usize, exp: bool) -> String {
    xs.iter()
        .map(|x| {
            if exp {
                format!("{x:.digits$e}")
            } else {
                format!("{x:.digits$}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_registered_study_has_a_claims_file_and_every_claims_file_a_study() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        for name in names() {
            assert!(
                root.join("data/studies").join(name).join("claims.toml").exists(),
                "{name}"
            );
        }
        for e in std::fs::read_dir(root.join("data/studies")).unwrap() {
            let path = e.unwrap().path();
            if path.join("claims.toml").exists() {
                let name = path.file_name().unwrap().to_str().unwrap().to_string();
                assert!(names().contains(&name.as_str()), "{name} is not registered");
            }
        }
    }

    #[test]
    fn an_unknown_study_is_refused_with_the_list() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let e = reproduce(root, "nesterenko", true, true).unwrap_err().to_string();
        assert!(
            e.contains("no such study") && e.contains("nesterenko-solitary-wave"),
            "{e}"
        );
    }

    #[test]
    fn slope_of_a_line() {
        assert!((slope(&[1.0, 2.0, 3.0], &[1.0, 3.0, 5.0]) - 2.0).abs() < 1e-15);
    }
}
