//! The one table from the library's names for settings (scene keys such as
//! `run.rtol`, run options such as `resume`) to this front end's flags, and
//! the translation of library messages into them.
//!
//! Library messages name a setting in backticks (`` `run.rtol` ``), and a
//! setting that is refused as `key = value is not allowed: …`; both become
//! the flag here (`--rtol`). Scene files keep the keys: a message about a
//! scene file's value names its key and line itself.

/// Library names and the flags that set them.
pub(crate) const KEY_FLAGS: &[(&str, &str)] = &[
    ("run.integrator", "--integrator"),
    ("run.dt_us", "--dt"),
    ("run.rtol", "--rtol"),
    ("run.atol", "--atol"),
    ("run.t_end_us", "--t-end"),
    ("run.until", "--until"),
    ("run.max_steps", "--max-steps"),
    ("series.sample_us", "--sample-us"),
    ("series.every", "--every"),
    ("series", "--series"),
    ("impulse.velocity_mm_per_us", "--velocity"),
    ("kernel", "--kernel"),
    ("resume", "--resume"),
    ("force", "--force"),
    ("out", "--out"),
    ("vary", "--vary"),
    ("signal", "--signal"),
    ("weights", "--weights"),
    ("signal-scale", "--signal-scale"),
    ("time-shift-us", "--time-shift-us"),
    ("data", "--data"),
    ("max_evaluations", "--max-evaluations"),
];

/// The flag that sets library setting `key`, if one does.
pub(crate) fn flag(key: &str) -> Option<&'static str> {
    KEY_FLAGS.iter().find(|(k, _)| *k == key).map(|(_, f)| *f)
}

/// `message` with every backticked setting and every refused setting's
/// name (`key = …` at the start of the message or of a cause after
/// `": "`, keys joined by `/`) replaced by its flag.
pub(crate) fn for_cli(message: &str) -> String {
    let mut out = message.to_string();
    for (key, flag) in KEY_FLAGS {
        out = out.replace(&format!("`{key}`"), flag);
    }
    // The names of refused settings: "run.rtol/run.atol = 1e-9 is not allowed".
    let mut parts: Vec<String> = out.split(": ").map(str::to_string).collect();
    for part in &mut parts {
        if let Some((names, rest)) = part.split_once(" = ") {
            let flags: Option<Vec<&str>> = names.split('/').map(flag).collect();
            if let Some(flags) = flags {
                *part = format!("{} = {rest}", flags.join("/"));
            }
        }
    }
    parts.join(": ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_names_become_flags() {
        assert_eq!(
            for_cli("run.rtol/run.atol = 1e-9 is not allowed: `run.rtol` and `run.atol` set the RK45 tolerances"),
            "--rtol/--atol = 1e-9 is not allowed: --rtol and --atol set the RK45 tolerances"
        );
        assert_eq!(
            for_cli("out = dir is not allowed: add `resume` to continue it, or `force` to start over"),
            "--out = dir is not allowed: add --resume to continue it, or --force to start over"
        );
        // A name no flag sets, and text that only looks like one, stay.
        assert_eq!(for_cli("checkpoint = x: a = b"), "checkpoint = x: a = b");
        assert_eq!(for_cli("`series.sample_us` 0.01"), "--sample-us 0.01");
    }

    #[test]
    fn every_flag_in_the_table_exists() {
        use clap::CommandFactory;
        let cli = crate::Cli::command();
        let mut longs: Vec<String> = Vec::new();
        for sub in cli.get_subcommands() {
            longs.extend(
                sub.get_arguments()
                    .filter_map(|a| a.get_long().map(|l| format!("--{l}"))),
            );
        }
        for (key, flag) in KEY_FLAGS {
            assert!(
                longs.iter().any(|l| l == flag),
                "{key} → {flag}: no subcommand has {flag}"
            );
        }
    }
}
