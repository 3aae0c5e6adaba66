//! The `--threads` option every tool shares, as a clap value parser.

/// The most worker threads a tool takes. Far above any core count a tool
/// meets, and low enough that a typo (`--threads 100000`) is an error rather
/// than minutes spent starting threads: on 2 cores, 40 × 40 pairwise
/// matching took 0.05 s with 2 or 64 threads, 0.6 s with 500, 19 s with
/// 2,000 and did not finish in 10 s with 100,000 (issue 29).
pub const MAX_THREADS: usize = 256;

/// A thread count in `1..=MAX_THREADS`; the error says why, for clap to
/// print beside the option.
pub fn parse(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1 (leave --threads out for the default)".into()),
        Ok(n) if n > MAX_THREADS => Err(format!(
            "must be at most {MAX_THREADS} ({n} threads would take longer to start than to work; this machine has {} cores)",
            std::thread::available_parallelism().map_or(1, |c| c.get())
        )),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("not a thread count: {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_out_of_range_are_refused_naming_the_bound() {
        assert_eq!(parse("1"), Ok(1));
        assert_eq!(parse("256"), Ok(256));
        assert!(parse("0").unwrap_err().contains("at least 1"));
        let e = parse("100000").unwrap_err();
        assert!(e.contains("at most 256"), "{e}");
        assert!(parse("-1").unwrap_err().contains("not a thread count"));
        assert!(parse("99999999999999999999999").is_err());
    }
}
