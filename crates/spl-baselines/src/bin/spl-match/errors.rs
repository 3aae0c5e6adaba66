//! Library errors as the command line shows them: parameters named as the
//! options typed, descriptor rows named with their file.

use crate::cli::Cli;
use clap::CommandFactory;
use std::path::Path;

/// Library parameter names that are not their option's name with `_` for `-`.
const RENAMED: [(&str, &str); 2] = [
    ("random_projection", "projection"),
    ("window", "fan-out-window"),
];

/// The option of `subcommand` that sets the library parameter `name`
/// (`columns_per_pattern` → `--columns-per-pattern`), if it has one.
pub(crate) fn option_for(subcommand: &str, name: &str) -> Option<String> {
    let cmd = Cli::command();
    let sub = cmd.find_subcommand(subcommand)?;
    let has = |long: &str| sub.get_arguments().any(|a| a.get_long() == Some(long));
    let kebab = name.replace('_', "-");
    if has(&kebab) {
        return Some(format!("--{kebab}"));
    }
    RENAMED
        .iter()
        .find(|(lib, long)| *lib == name && has(long))
        .map(|(_, long)| format!("--{long}"))
}

/// `text` with every `NAME = ` of a library parameter of `subcommand` written
/// as its option (`max_active_columns = 100` → `--max-active-columns = 100`).
pub(crate) fn options_in(subcommand: &str, text: &str) -> String {
    let cmd = Cli::command();
    let Some(sub) = cmd.find_subcommand(subcommand) else {
        return text.to_string();
    };
    let mut out = text.to_string();
    for long in sub.get_arguments().filter_map(|a| a.get_long()) {
        let lib = RENAMED
            .iter()
            .find(|(_, l)| *l == long)
            .map_or(long.replace('-', "_"), |(lib, _)| lib.to_string());
        let pattern = format!("{lib} = ");
        let mut rewritten = String::with_capacity(out.len());
        let mut rest = out.as_str();
        while let Some(i) = rest.find(&pattern) {
            let word_start = rest[..i]
                .chars()
                .next_back()
                .is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == '-'));
            rewritten.push_str(&rest[..i]);
            if word_start {
                rewritten.push_str(&format!("--{long} = "));
            } else {
                rewritten.push_str(&pattern);
            }
            rest = &rest[i + pattern.len()..];
        }
        rewritten.push_str(rest);
        out = rewritten;
    }
    out
}

/// A matcher's error as the command line should show it: a parameter named as
/// the option the user typed (`--sparsity`), other parameters in its reason
/// too, and descriptor rows named with their file.
pub(crate) fn for_the_command_line(
    e: spl_baselines::Error,
    subcommand: &str,
    reference: Option<&Path>,
    query: Option<&Path>,
) -> spl_baselines::Error {
    use spl_baselines::Error::Core;
    match e {
        Core(spl_core::Error::Param {
            name,
            value,
            reason,
        }) => Core(spl_core::Error::Param {
            name: option_for(subcommand, &name).unwrap_or(name),
            value,
            reason: options_in(subcommand, &reason),
        }),
        Core(spl_core::Error::ZeroNorm {
            what,
            first,
            count,
            total,
            rows,
            min_norm,
        }) => {
            let file = if what.starts_with("reference") {
                reference.map(|p| format!(" {} (--reference)", p.display()))
            } else if what.starts_with("query") {
                query.map(|p| format!(" {} (--query)", p.display()))
            } else {
                None
            };
            Core(spl_core::Error::ZeroNorm {
                what: format!("{what}{}", file.unwrap_or_default()),
                first,
                count,
                total,
                rows,
                min_norm,
            })
        }
        e => e,
    }
}
