//! The value syntax of the command line: grain counts (`N`, `A..=B`,
//! lists), numeric axes (`x`, `START:STOP:STEP`, lists) and numbered
//! grains or contacts (`1,5,N`).

use anyhow::{Context, Result, bail};

/// `N`, `A..=B` or `a,b,c` as grain counts.
pub fn parse_grains(s: &str) -> Result<Vec<usize>> {
    let num = |x: &str| {
        x.trim().parse::<usize>().with_context(|| {
            format!("--grains: `{x}` is not a whole number of grains (allowed: N, A..=B, or a list a,b,c)")
        })
    };
    if let Some((a, b)) = s.split_once("..=") {
        let (a, b) = (num(a)?, num(b)?);
        if b < a {
            bail!("--grains {s}: the range is empty (end {b} < start {a})");
        }
        return Ok((a..=b).collect());
    }
    // A range in another notation: say how this one is written.
    let range = s.split_once("..").or_else(|| s.split_once(':'));
    if let Some((a, b)) = range
        && let (Ok(a), Ok(b)) = (a.trim().parse::<usize>(), b.trim().parse::<usize>())
    {
        bail!("--grains {s}: a range of grain counts is written A..=B, both ends included (here {a}..={b})");
    }
    s.split(',').map(num).collect()
}

/// `x`, `START:STOP:STEP` (inclusive) or `a,b,c` as numbers.
pub fn parse_axis(name: &str, s: &str) -> Result<Vec<f64>> {
    let num = |x: &str| {
        x.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .with_context(|| format!("--{name}: `{x}` is not a finite number"))
    };
    let parts: Vec<&str> = s.split(':').collect();
    match parts.as_slice() {
        [a, b, step] => {
            let (a, b, step) = (num(a)?, num(b)?, num(step)?);
            if !(step > 0.0) {
                bail!("--{name} {s}: the step must be > 0");
            }
            if b < a {
                bail!("--{name} {s}: the range is empty (stop {b} < start {a})");
            }
            let n = ((b - a) / step + 1e-9).floor() as usize;
            // Round to the decimals the range is written with, so
            // 0:0.3:0.1 gives 0.3, not 0.30000000000000004.
            let decimals = |x: &str| -> Option<usize> {
                let x = x.trim();
                if x.contains(['e', 'E']) {
                    return None;
                }
                Some(x.split_once('.').map_or(0, |(_, d)| d.len()))
            };
            let places = match (decimals(parts[0]), decimals(parts[2])) {
                (Some(p), Some(q)) => Some(p.max(q)),
                _ => None,
            };
            Ok((0..=n)
                .map(|k| {
                    let x = a + k as f64 * step;
                    match places {
                        Some(d) => format!("{x:.d$}").parse().unwrap_or(x),
                        None => x,
                    }
                })
                .collect())
        }
        [_] => s.split(',').map(num).collect(),
        _ => bail!("--{name} {s}: use a number, START:STOP:STEP or a comma-separated list"),
    }
}

/// A list of grain (`first` = 1) or contact (`first` = 0) numbers up to
/// `n`; `N` or `last` means `n`, `all` every number first…n.
pub fn parse_numbers_out(flag: &str, what: &str, list: &str, first: usize, n: usize) -> Result<Vec<usize>> {
    if list.trim().eq_ignore_ascii_case("all") {
        return Ok((first..=n).collect());
    }
    list.split(',')
        .map(|s| {
            let s = s.trim();
            if s.eq_ignore_ascii_case("n") || s == "last" {
                return Ok(n);
            }
            // The range is checked where the series is set up.
            s.parse::<usize>()
                .with_context(|| format!("--{flag}: `{s}` is not a {what} number (use {first}…{n} or N)"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn examples() {
        assert_eq!(parse_grains("3..=5").unwrap(), vec![3, 4, 5]);
        assert_eq!(parse_grains("4, 7").unwrap(), vec![4, 7]);
        assert_eq!(parse_axis("taper", "0:0.3:0.1").unwrap(), vec![0.0, 0.1, 0.2, 0.3]);
        assert_eq!(parse_axis("omega", "0.05").unwrap(), vec![0.05]);
        assert!(parse_axis("taper", "0:1:0").is_err());
        assert!(parse_axis("taper", "1:0:0.1").is_err());
        assert!(parse_axis("taper", "nan").is_err());
        assert!(parse_grains("5..=3").is_err());
        for other in ["3..20", "3:20", " 3 .. 20"] {
            let e = parse_grains(other).unwrap_err().to_string();
            assert!(e.contains("written A..=B") && e.contains("3..=20"), "{other}: {e}");
        }
        assert_eq!(
            parse_numbers_out("contacts-out", "contact", "0,N", 0, 20).unwrap(),
            vec![0, 20]
        );
        assert_eq!(
            parse_numbers_out("grains-out", "grain", "all", 1, 4).unwrap(),
            vec![1, 2, 3, 4]
        );
        assert_eq!(
            parse_numbers_out("contacts-out", "contact", "all", 0, 2).unwrap(),
            vec![0, 1, 2]
        );
    }

    proptest! {
        // Whatever is typed, the parsers answer with values or an error
        // that names the flag; they never panic.
        #[test]
        fn parsers_never_panic(s in "\\PC{0,40}") {
            if let Err(e) = parse_grains(&s) {
                prop_assert!(e.to_string().contains("--grains"));
            }
            if let Err(e) = parse_axis("taper", &s) {
                prop_assert!(e.to_string().contains("--taper"));
            }
            let _ = parse_numbers_out("grains-out", "grain", &s, 1, 20);
        }

        #[test]
        fn parsers_on_number_like_text(s in "[0-9.:,=e+-]{0,24}") {
            let _ = parse_grains(&s);
            if let Ok(v) = parse_axis("omega", &s) {
                prop_assert!(v.iter().all(|x| x.is_finite()));
            }
        }

        // A range holds every grid value from start to stop in order, at the
        // written decimals, and no value past stop.
        #[test]
        fn ranges_are_inclusive_and_rounded(a in 0u32..500, len in 0u32..60, step in 1u32..50) {
            let (a, step) = (a as f64 / 100.0, step as f64 / 100.0);
            let b = a + len as f64 * step;
            let text = format!("{a:.2}:{b:.2}:{step:.2}");
            let v = parse_axis("taper", &text).unwrap();
            prop_assert_eq!(v.len(), len as usize + 1);
            for (k, x) in v.iter().enumerate() {
                let want: f64 = format!("{:.2}", a + k as f64 * step).parse().unwrap();
                prop_assert_eq!(*x, want);
            }
        }

        #[test]
        fn grain_ranges(a in 0usize..1000, len in 0usize..100) {
            let v = parse_grains(&format!("{a}..={}", a + len)).unwrap();
            prop_assert_eq!(v, (a..=a + len).collect::<Vec<_>>());
        }
    }
}
