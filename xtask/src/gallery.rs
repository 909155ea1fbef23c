//! `cargo xtask gallery`: one figure per physics feature beyond the paper,
//! written to `data/gallery/` with the scene files and commands that make
//! them (`data/gallery/README.md`).
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;

use crate::reproduce::Bin;

/// (name, what it shows, scene, run flags, plot columns or a sweep).
struct Figure {
    name: &'static str,
    caption: &'static str,
    scene: &'static str,
    run: &'static [&'static str],
    columns: &'static str,
}

const FIGURES: [Figure; 5] = [
    Figure {
        name: "precompressed_pulse",
        caption: "A small impulse (10⁻⁴ mm/µs) on 40 SiC spheres under 0.5 kN travels as a linear, dispersive \
                  wave at the long-wave sound speed c0 = a √(K2/m): the kinetic energy of grains 10, 20 and 30.",
        scene: "[chain]\nkind = \"monodisperse\"\ngrains = 40\nradius_mm = 5.0\n[load]\nforce_kn = 0.5\n\
                [impulse]\nvelocity_mm_per_us = 1e-4\n[run]\nuntil = \"t-end\"\nt_end_us = 180.0\n",
        run: &["--grains-out", "10,20,30", "--every", "50"],
        columns: "ke_j_g10,ke_j_g20,ke_j_g30",
    },
    Figure {
        name: "damped_chain_energy",
        caption: "The paper's N = 20, q = 0.1 chain with a viscous dashpot (γ = 0.2 kN·µs/mm) in every contact \
                  and no restitutive loss: total, kinetic and stored energy (the dashpot takes what is missing).",
        scene: "[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n[dissipation]\nmodel = \"viscous\"\n\
                gamma = 0.2\n[run]\nuntil = \"t-end\"\nt_end_us = 150.0\n",
        run: &["--energy", "--grains-out", "1,N", "--every", "50"],
        columns: "e_total_j,ke_total_j,pe_j",
    },
    Figure {
        name: "column_under_gravity",
        caption: "A column of 10 SiC spheres (R = 5 mm) standing on the right wall under g = 10⁻⁴ mm/µs² \
                  (a weight of 0.17 kN per grain, to be visible), struck at its top at 1 m/s: the force at the \
                  top contact, the middle one and the floor, from their static values.",
        scene: "[chain]\nkind = \"monodisperse\"\ngrains = 10\nradius_mm = 5.0\n[left]\nkind = \"free\"\n\
                [body_force]\nacceleration_mm_per_us2 = 1e-4\n[impulse]\nvelocity_mm_per_us = 0.001\n\
                [run]\nuntil = \"t-end\"\nt_end_us = 150.0\n",
        run: &["--contacts-out", "1,5,N", "--grains-out", "1", "--every", "50"],
        columns: "force_kn_c1,force_kn_c5,force_kn_c10",
    },
    Figure {
        name: "kuwabara_kono_column",
        caption: "Kuwabara–Kono dissipation (γ = 2 kN·µs/mm^{3/2}) in a tapered chain: the kinetic energy \
                  of the first and last grains.",
        scene: "[chain]\nkind = \"tapered\"\ngrains = 15\ntaper = 0.05\n[dissipation]\nmodel = \"kuwabara-kono\"\n\
                gamma = 2.0\n[run]\nuntil = \"t-end\"\nt_end_us = 120.0\n",
        run: &["--grains-out", "1,N", "--every", "50"],
        columns: "ke_j_g1,ke_j_g15",
    },
    Figure {
        name: "force_pulse",
        caption: "A half-sine force (2 kN for 10 µs) pushes grain 1 of the paper's N = 20, q = 0.1 chain at rest \
                  (ω = 0.05): the work it does (ledger) against what is kinetic, stored and lost to ω.",
        scene: "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n[[force]]\ngrain = 1\n\
                kind = \"half-sine\"\namplitude_kn = 2.0\nduration_us = 10.0\n[run]\nuntil = \"t-end\"\nt_end_us = 80.0\n",
        run: &["--energy", "--grains-out", "1,N", "--every", "50"],
        columns: "work_in_j,ke_total_j,pe_j,dissipated_omega_j",
    },
];

/// The README's front picture: the paper's N = 20, q = 0.1 chain (ω =
/// 0.05) struck at 10 m/s, animated over twice its first-peak time.
fn paper_chain_animation(b: &Bin, readme: &mut String) -> Result<()> {
    const SCENE: &str = "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n[run]\nuntil = \"t-end\"\nt_end_us = 70.0\n";
    const RUN: [&str; 4] = ["--grains-out", "all", "--sample-us", "0.25"];
    const ANIMATE: [&str; 6] = ["--frames", "140", "--fps", "20", "--size", "960x300"];
    let scene = b.p("paper_chain.toml");
    std::fs::write(&scene, SCENE)?;
    let csv = b.p("paper_chain.csv");
    let mut args = vec!["run", "--scene", scene.as_str(), "--series", csv.as_str()];
    args.extend(RUN);
    b.run(&args)?;
    let gif = b.p("paper_chain.gif");
    let mut args = vec!["animate", "--quiet", "--input", csv.as_str(), "--out", gif.as_str()];
    args.extend(ANIMATE);
    b.run(&args)?;
    writeln!(
        readme,
        "\n## paper_chain\n\n![the paper's chain, animated](paper_chain.gif)\n\nThe paper's N = 20, q = 0.1 \
         chain (ω = 0.05) struck at 10 m/s: every grain coloured by log10 of its kinetic energy over 70 µs, twice \
         the time of its first peaks, the displacements drawn so the largest is a tenth of the smallest radius. \
         `hertzchain run --scene paper_chain.toml --series paper_chain.csv {}`, then `hertzchain animate --input \
         paper_chain.csv --out paper_chain.gif {}`.",
        RUN.join(" "),
        ANIMATE.join(" ")
    )?;
    Ok(())
}

pub fn gallery(root: &Path) -> Result<()> {
    let out = root.join("data/gallery");
    let b = Bin::release(root, out.clone())?;
    let mut readme = String::from(
        "# Gallery: physics beyond the paper\n\nRegenerated by `cargo xtask gallery`. Each figure comes from the \
         scene file beside it:\n`hertzchain run --scene NAME.toml --series NAME.csv FLAGS`, then\n\
         `hertzchain plot series --input NAME.csv --columns COLUMNS --out NAME.png`.\n",
    );
    paper_chain_animation(&b, &mut readme)?;
    for f in &FIGURES {
        let scene = b.p(&format!("{}.toml", f.name));
        std::fs::write(&scene, f.scene)?;
        let csv = b.p(&format!("{}.csv", f.name));
        let mut args = vec!["run", "--scene", scene.as_str(), "--series", csv.as_str()];
        args.extend(f.run);
        b.run(&args)?;
        let png = b.p(&format!("{}.png", f.name));
        b.run(&["plot", "series", "--input", &csv, "--columns", f.columns, "--out", &png])?;
        writeln!(
            readme,
            "\n## {}\n\n![{}]({}.png)\n\n{}\n\nFlags: `{}`; columns `{}`.",
            f.name,
            f.name,
            f.name,
            f.caption,
            f.run.join(" "),
            f.columns
        )?;
    }
    // A sweep over a key the paper has no axis for: T_N and F_N of the
    // paper's chain against the precompression.
    let sweep = b.p("preload_sweep");
    let base = b.p("preload_sweep.toml");
    std::fs::write(
        &base,
        "[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n[load]\nforce_kn = 0.01\n[impulse]\nvelocity_mm_per_us = 0.01\n",
    )?;
    b.run(&[
        "sweep",
        "--quiet",
        "--force",
        "--scene",
        &base,
        "--set",
        "load.force_kn=0.001,0.003,0.01,0.03,0.1,0.3,1",
        "--set",
        "chain.taper=0,0.05,0.1",
        "--out",
        &sweep,
    ])?;
    for (y, name) in [("t_n", "preload_sweep_t_n.png"), ("f_n", "preload_sweep_f_n.png")] {
        b.run(&[
            "plot",
            "line",
            "--input",
            &sweep,
            "--x",
            "load.force_kn",
            "--y",
            y,
            "--by",
            "taper",
            "--out",
            &b.p(name),
        ])?;
    }
    readme.push_str(
        "\n## preload_sweep\n\n![T_N](preload_sweep_t_n.png) ![F_N](preload_sweep_f_n.png)\n\n\
         T_N and F_N of N = 20 SiC chains (q = 0, 0.05, 0.1) struck at 10 m/s against the precompression F0 \
         (F_N is the ratio of the dynamic forces F − F0): `hertzchain sweep --scene preload_sweep.toml --set \
         load.force_kn=0.001,0.003,0.01,0.03,0.1,0.3,1 --set chain.taper=0,0.05,0.1 --out preload_sweep`, then \
         `hertzchain plot line --input preload_sweep --x load.force_kn --y t_n --by taper`.\n",
    );
    // A frequency sweep of a wall-driven, precompressed chain: the
    // transmission spectrum and its cutoff.
    let spec = b.p("transmission_spectrum");
    let base = b.p("transmission_spectrum.toml");
    std::fs::write(
        &base,
        "[chain]\nkind = \"monodisperse\"\ngrains = 16\n[load]\nforce_kn = 0.5\n[dissipation]\ndrag = 20.0\n\
         [left.motion]\nkind = \"sine\"\namplitude_mm = 1e-6\nfrequency_khz = 20.0\n",
    )?;
    b.run(&[
        "sweep",
        "--quiet",
        "--force",
        "--scene",
        &base,
        "--set",
        "left.motion.frequency_khz=2.5:120:2.5",
        "--t-end",
        "1600",
        "--out",
        &spec,
    ])?;
    b.run(&[
        "plot",
        "line",
        "--input",
        &spec,
        "--x",
        "left.motion.frequency_khz",
        "--y",
        "transmission",
        "--out",
        &b.p("transmission_spectrum.png"),
    ])?;
    readme.push_str(
        "\n## transmission_spectrum\n\n![transmission](transmission_spectrum.png)\n\n\
         16 SiC spheres (R = 5 mm) under F0 = 0.5 kN, the left wall shaken at 1 nm and a light drag (η = 20 \
         kN·µs/mm) so the start-up transient dies: the RMS dynamic force on the far wall over the driven wall's, \
         in the last five periods of 1.6 ms. The chain passes frequencies below the lattice cutoff \
         f_c = 2 √(K2/m) / 2π = 66.6 kHz (K2 = (3/2) k δ0^{1/2}) and above it the wave is evanescent \
         (e^{−κa} per grain, cosh(κa/2) = f/f_c; tested in `tests/it/drive.rs`); the floor near 1e-5 is the \
         Hertz law's rectified, zero-frequency response. `hertzchain sweep --scene transmission_spectrum.toml \
         --set left.motion.frequency_khz=2.5:120:2.5 --t-end 1600 --out transmission_spectrum`, then \
         `hertzchain plot line --input transmission_spectrum --x left.motion.frequency_khz --y transmission`.\n",
    );
    std::fs::write(out.join("README.md"), readme)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
