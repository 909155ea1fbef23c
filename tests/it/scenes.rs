//! Chains as data: patterned (decorated) chains, seeded disorder, ensembles.

use hertzchain_core::{ChainSpec, Disorder, Distribution};
use hertzchain_study::ensemble::{Stats, run_ensemble};
use hertzchain_study::scene::Scene;
use hertzchain_study::{RunConfig, run};

const STEEL: &str = "[materials.steel]\ndensity_mg_per_mm3 = 7.8\nyoungs_modulus_gpa = 200.0\npoisson_ratio = 0.3\n";

#[test]
fn a_pattern_chain_is_the_chain_written_out() {
    // Two grains per unit (5 mm SiC, 1.5 mm steel), 4 units tapered by 5 %
    // each, a 2 mm tail: the same bits as the explicit chain.
    let pattern = Scene::parse(&format!(
        "omega = 0.03\n[chain]\nkind = \"pattern\"\nunit = [{{ radius_mm = 5.0 }}, {{ radius_mm = 1.5, material = \"steel\" }}]\n\
         repeat = 4\ntaper = 0.05\ntail = [{{ radius_mm = 2.0 }}]\n{STEEL}"
    ))
    .unwrap();
    let mut radii = Vec::new();
    let mut names = Vec::new();
    for u in 0..4 {
        let s = 0.95f64.powi(u);
        radii.extend([5.0 * s, 1.5 * s]);
        names.extend(["\"sic\"", "\"steel\""]);
    }
    radii.push(2.0);
    names.push("\"sic\"");
    let list = |v: &[String]| v.join(", ");
    let explicit = Scene::parse(&format!(
        "omega = 0.03\n[chain]\nkind = \"explicit\"\nradii_mm = [{}]\nmaterials = [{}]\n{STEEL}",
        list(&radii.iter().map(|r: &f64| format!("{r:?}")).collect::<Vec<_>>()),
        list(&names.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    ))
    .unwrap();
    let (a, b) = (pattern.chain.build().unwrap(), explicit.chain.build().unwrap());
    assert_eq!(a.radius_mm(), b.radius_mm());
    assert_eq!(a.material(), b.material());
    let cfg = RunConfig::default();
    assert_eq!(run(&pattern.chain, &cfg).unwrap(), run(&explicit.chain, &cfg).unwrap());
}

fn disorder(distribution: Distribution, relative: f64, seed: u64) -> Disorder {
    Disorder {
        relative,
        on_mass: false,
        distribution,
        seed,
    }
}

#[test]
fn seeded_disorder_is_reproducible_and_has_its_stated_moments() {
    for dist in [Distribution::Uniform, Distribution::Normal, Distribution::Lognormal] {
        let d = disorder(dist, 0.1, 42);
        let x = d.multipliers(40_000).unwrap();
        assert_eq!(
            x,
            d.multipliers(40_000).unwrap(),
            "{dist:?}: the same seed, the same draws"
        );
        assert_ne!(x, disorder(dist, 0.1, 43).multipliers(40_000).unwrap());
        let s = Stats::of(&x).unwrap();
        // Mean 1 and standard deviation 0.1, to sampling error (4 σ).
        assert!((s.mean - 1.0).abs() < 4.0 * 0.1 / 200.0, "{dist:?}: mean {}", s.mean);
        assert!((s.sd / 0.1 - 1.0).abs() < 0.03, "{dist:?}: sd {}", s.sd);
        assert!(x.iter().all(|&v| v > 0.0));
    }
    // The stream is pinned (golden values, recorded when the disorder was
    // written): the first draws of seed 1 (ChaCha8 and the documented
    // mapping) must stay these on every machine and version, or a seed
    // would no longer name the same chain.
    let first = disorder(Distribution::Uniform, 0.1, 1).multipliers(3).unwrap();
    assert_eq!(first, [0.9662200430002313, 0.8546406528365543, 1.0334494278734425]);
    let normal = disorder(Distribution::Normal, 0.1, 1).multipliers(3).unwrap();
    assert_eq!(normal, [1.088815297189083, 1.0258089893650406, 0.979988634988436]);
    // On the masses, radii change by the cube root.
    let m = Disorder {
        on_mass: true,
        ..disorder(Distribution::Uniform, 0.1, 1)
    };
    for (a, b) in m.multipliers(3).unwrap().iter().zip(&first) {
        assert!((a - b.cbrt()).abs() < 1e-15);
    }
}

#[test]
fn ensemble_statistics_are_those_of_its_realisations() {
    let mut spec = ChainSpec::doney_sen_tapered(10, 0.05, 0.05);
    spec.disorder = Some(disorder(Distribution::Lognormal, 0.05, 7));
    let cfg = RunConfig::default();
    let e = run_ensemble(&spec, &cfg, 24).unwrap();
    assert_eq!(e.failed, 0);
    // In seed order, each the direct run of its seed.
    for (i, r) in e.realisations.iter().enumerate() {
        assert_eq!(r.seed, 7 + i as u64);
        let mut s = spec.clone();
        s.disorder = Some(disorder(Distribution::Lognormal, 0.05, r.seed));
        assert_eq!(r.outcome.as_ref(), Some(&run(&s, &cfg).unwrap()));
    }
    let t: Vec<f64> = e
        .realisations
        .iter()
        .map(|r| r.outcome.as_ref().unwrap().t_n.value.unwrap())
        .collect();
    let direct = Stats::of(&t).unwrap();
    assert_eq!(e.t_n, Some(direct));
    let mean = t.iter().sum::<f64>() / t.len() as f64;
    assert!((direct.mean - mean).abs() < 1e-15);
    assert!(direct.q05 <= direct.q50 && direct.q50 <= direct.q95 && direct.sd > 0.0);
    // Different realisations differ; without disorder the ensemble is refused.
    assert!(t.windows(2).any(|w| w[0] != w[1]));
    assert!(run_ensemble(&ChainSpec::doney_sen_tapered(10, 0.05, 0.05), &cfg, 3).is_err());
}

/// The TOML blocks of a Markdown or module-doc text.
fn toml_blocks(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur: Option<String> = None;
    for line in text.lines() {
        let l = line
            .strip_prefix("//! ")
            .or_else(|| line.strip_prefix("//!"))
            .unwrap_or(line);
        match (&mut cur, l.trim_start()) {
            (None, "```toml") => cur = Some(String::new()),
            (Some(b), "```") => {
                out.push(std::mem::take(b));
                cur = None;
            }
            (Some(b), _) => {
                b.push_str(l);
                b.push('\n');
            }
            _ => {}
        }
    }
    out
}

#[test]
fn the_guides_scene_reference_is_the_parsers() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let module = std::fs::read_to_string(root.join("crates/study/src/scene/mod.rs")).unwrap();
    let reference = std::fs::read_to_string(root.join("docs/scenes.md")).unwrap();
    // The guide's annotated file is the module documentation's, verbatim.
    assert_eq!(
        toml_blocks(&reference)[0],
        toml_blocks(&module)[0],
        "docs/scenes.md drifted from scene/mod.rs"
    );
    // Every TOML block of the guide and the README is a scene the parser
    // takes, every key known.
    let mut checked = 0;
    for dir in [root.join("docs"), root.clone()] {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "md") {
                for block in toml_blocks(&std::fs::read_to_string(&path).unwrap()) {
                    if let Err(e) = Scene::parse(&block) {
                        panic!("{}: a scene block does not parse: {e}\n{block}", path.display());
                    }
                    checked += 1;
                }
            }
        }
    }
    assert!(checked >= 3, "{checked} blocks");
}

#[test]
fn a_disorder_without_a_distribution_is_uniform() {
    let base = "[chain]\nkind = \"monodisperse\"\ngrains = 6\n[disorder]\nradius_rel = 0.05\nseed = 2\n";
    let bare = Scene::parse(base).unwrap().chain;
    let named = Scene::parse(&format!("{base}distribution = \"uniform\"\n"))
        .unwrap()
        .chain;
    assert_eq!(bare.disorder.unwrap().distribution, Distribution::Uniform);
    assert_eq!(bare, named);
}
