//! The run record every tool writes beside its outputs.
//!
//! Each spl tool already writes one JSON file that describes its outputs
//! (`run.json`, `metrics.json`, a descriptors' sidecar, …); a [`RunRecord`]
//! goes into it as its `"record"` field and answers, in the same shape for
//! every tool, what made the outputs: which tool at which version, built from
//! which git commit by which rustc, with which tch and libtorch, on which
//! device and CPU, from which command line with which settings, and when.
//!
//! The commit and the rustc are fixed when this crate is built (its
//! `build.rs`; `SPL_GIT_COMMIT` overrides the commit, and a checkout without
//! `.git` or without git records `unknown`). The torch fields are filled by
//! the crate that links libtorch (`spl_torch::fill_record`); tools that do not
//! link it leave them `None`.
//!
//! ```
//! use spl_core::record::RunRecord;
//! let mut r = RunRecord::start("spl-match", "0.1.0")
//!     .with_settings(serde_json::json!({"options": {"ds": "10"}}));
//! r.resolve("threads", 2);
//! let mut out = serde_json::json!({"method": "seqslam"});
//! r.insert_into(&mut out);
//! assert_eq!(out["record"]["tool"], "spl-match");
//! assert_eq!(out["record"]["settings"]["resolved"]["threads"], 2);
//! ```

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::time::{SystemTime, UNIX_EPOCH};

/// The key under which a record sits in a tool's JSON output.
pub const FIELD: &str = "record";

/// The value of [`RunRecord::format`].
pub const FORMAT: &str = "spl-run-record/1";

/// What made a tool's outputs. See the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// [`FORMAT`].
    pub format: String,
    /// The binary, e.g. `spl-extract`.
    pub tool: String,
    /// The version of the crate that holds the binary (`CARGO_PKG_VERSION`).
    pub version: String,
    /// The git commit the binaries were built from (`git rev-parse HEAD`,
    /// `SPL_GIT_COMMIT`, or `unknown`).
    pub git_commit: String,
    /// Whether tracked files differed from that commit when the build
    /// recorded it (`None`: not known, e.g. without git or with
    /// `SPL_GIT_COMMIT`). The record is taken when HEAD moves, so an edit
    /// made after the last commit or checkout is not seen.
    #[serde(default)]
    pub git_dirty: Option<bool>,
    /// `rustc -V` of the compiler that built the binaries.
    pub rustc: String,
    /// The tch crate's version; `None` for tools that do not link libtorch.
    #[serde(default)]
    pub tch: Option<String>,
    /// The version of the libtorch in use; `None` for tools that do not link
    /// libtorch (or when it cannot be told).
    #[serde(default)]
    pub libtorch: Option<String>,
    /// The device the work ran on (`cpu`, `cuda:0`); `None` where it does not apply.
    #[serde(default)]
    pub device: Option<String>,
    /// The command line, one argument per entry (argv, the program first).
    pub command: Vec<String>,
    /// The resolved settings: the parsed options after defaults
    /// (`"options"`, see [`options_json`]), and what the tool resolved at
    /// run time (`"resolved"`: threads, the precision actually used, …).
    pub settings: Value,
    /// When the run started, UTC, ISO 8601 (`2025-01-31T12:00:00Z`).
    pub started_utc: String,
    /// The CPU's `model name` from `/proc/cpuinfo`, if known.
    #[serde(default)]
    pub cpu: Option<String>,
}

impl RunRecord {
    /// A record of this process, started now: its argv, the build's commit and
    /// rustc, the CPU model; empty settings and no torch fields or device.
    /// `version` is the `CARGO_PKG_VERSION` of the tool's crate.
    pub fn start(tool: &str, version: &str) -> Self {
        RunRecord {
            format: FORMAT.into(),
            tool: tool.into(),
            version: version.into(),
            git_commit: git_commit().into(),
            git_dirty: git_dirty(),
            rustc: rustc().into(),
            tch: None,
            libtorch: None,
            device: None,
            command: std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect(),
            settings: Value::Object(Map::new()),
            started_utc: utc_iso8601(SystemTime::now()),
            cpu: cpu_model(),
        }
    }

    /// Replaces the settings (an object, e.g. `{"options": …}`).
    pub fn with_settings(mut self, settings: Value) -> Self {
        self.settings = settings;
        self
    }

    /// Replaces the recorded command line.
    pub fn with_command(mut self, command: Vec<String>) -> Self {
        self.command = command;
        self
    }

    /// Records the device the work ran on.
    pub fn with_device(mut self, device: impl Into<String>) -> Self {
        self.device = Some(device.into());
        self
    }

    /// Records a setting resolved at run time under `settings.resolved.<key>`
    /// (the settings become an object if they were not one).
    pub fn resolve(&mut self, key: &str, value: impl Serialize) {
        let value = serde_json::to_value(value).unwrap_or(Value::Null);
        if !self.settings.is_object() {
            self.settings = Value::Object(Map::new());
        }
        let resolved = self
            .settings
            .as_object_mut()
            .expect("an object")
            .entry("resolved")
            .or_insert_with(|| Value::Object(Map::new()));
        if !resolved.is_object() {
            *resolved = Value::Object(Map::new());
        }
        resolved
            .as_object_mut()
            .expect("an object")
            .insert(key.into(), value);
    }

    /// The record as JSON.
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("a run record serialises")
    }

    /// Puts the record into a JSON object as its [`FIELD`] (`"record"`);
    /// anything else than an object is left as it is.
    pub fn insert_into(&self, json: &mut Value) {
        if let Some(o) = json.as_object_mut() {
            o.insert(FIELD.into(), self.to_value());
        }
    }

    /// `output` serialised with this record as one more field, `"record"`,
    /// after its own (which keep their order). `output` must serialise as a
    /// map (a struct or a map) with no `"record"` of its own.
    pub fn attach<'a, T: Serialize>(&'a self, output: &'a T) -> WithRecord<'a, T> {
        WithRecord {
            output,
            record: self,
        }
    }

    /// The record of a tool's JSON output, if it has a readable one.
    pub fn from_output(json: &Value) -> Option<RunRecord> {
        serde_json::from_value(json.get(FIELD)?.clone()).ok()
    }
}

/// A tool's output with its record, from [`RunRecord::attach`].
#[derive(Debug, Serialize)]
pub struct WithRecord<'a, T: Serialize> {
    #[serde(flatten)]
    output: &'a T,
    record: &'a RunRecord,
}

/// The git commit these binaries were built from, or `unknown`.
pub fn git_commit() -> &'static str {
    env!("SPL_BUILD_GIT_COMMIT")
}

/// Whether the tree was dirty when the commit was recorded (see
/// [`RunRecord::git_dirty`]).
pub fn git_dirty() -> Option<bool> {
    match env!("SPL_BUILD_GIT_DIRTY") {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    }
}

/// `rustc -V` of the compiler that built these binaries, or `unknown`.
pub fn rustc() -> &'static str {
    env!("SPL_BUILD_RUSTC")
}

/// The `model name` of the first processor in `/proc/cpuinfo`, if any.
pub fn cpu_model() -> Option<String> {
    let text = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    cpu_model_of(&text)
}

fn cpu_model_of(cpuinfo: &str) -> Option<String> {
    cpuinfo.lines().find_map(|l| {
        let (k, v) = l.split_once(':')?;
        (k.trim() == "model name")
            .then(|| v.trim().to_string())
            .filter(|v| !v.is_empty())
    })
}

/// `t` in UTC as ISO 8601 with whole seconds, e.g. `2025-01-31T12:00:00Z`
/// (a time before 1970 reads as the epoch).
pub fn utc_iso8601(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's `civil_from_days`).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3_600,
        rem % 3_600 / 60,
        rem % 60
    )
}

/// Parses this process's command line into `P` like [`clap::Parser::parse`]
/// (printing help or the error and exiting where that would), and returns
/// with it the settings for a record: `{"options": …}` from
/// [`options_json`], plus `"subcommand"` when one was given.
#[cfg(feature = "clap")]
pub fn parse_args<P: clap::Parser>() -> (P, Value) {
    let mut cmd = P::command();
    let mut m = cmd.clone().get_matches();
    let settings = options_json(&cmd, &m);
    match P::from_arg_matches_mut(&mut m) {
        Ok(p) => (p, settings),
        Err(e) => e.format(&mut cmd).exit(),
    }
}

/// The options of a parsed command line after defaults, as a record's
/// settings: `{"subcommand": "fit", "options": {"name": value, …}}`
/// (`"subcommand"` only when one was given; a nested one reads `"a b"`).
/// Every option of the command and of the chosen subcommands is listed by
/// its long name (its id when it has none): a flag as `true`/`false`, a
/// count as a number, an option as the text it was given or defaulted to
/// (a list where it takes several values), and `null` when it has no value.
#[cfg(feature = "clap")]
pub fn options_json(cmd: &clap::Command, m: &clap::ArgMatches) -> Value {
    use clap::ArgAction;
    let mut options = Map::new();
    let mut names = Vec::new();
    let (mut cmd, mut m) = (cmd, m);
    loop {
        for arg in cmd.get_arguments() {
            let id = arg.get_id().as_str();
            let value = match arg.get_action() {
                ArgAction::Help
                | ArgAction::HelpShort
                | ArgAction::HelpLong
                | ArgAction::Version => continue,
                ArgAction::SetTrue | ArgAction::SetFalse => m
                    .try_get_one::<bool>(id)
                    .ok()
                    .flatten()
                    .map_or(Value::Null, |b| Value::Bool(*b)),
                ArgAction::Count => m
                    .try_get_one::<u8>(id)
                    .ok()
                    .flatten()
                    .map_or(Value::Null, |n| Value::from(*n)),
                _ => match m.try_get_raw(id).ok().flatten() {
                    None => Value::Null,
                    Some(raw) => {
                        let texts: Vec<Value> = raw
                            .map(|v| Value::String(v.to_string_lossy().into_owned()))
                            .collect();
                        let many = arg.get_num_args().is_some_and(|n| n.max_values() > 1)
                            || matches!(arg.get_action(), ArgAction::Append);
                        if many || texts.len() != 1 {
                            Value::Array(texts)
                        } else {
                            texts.into_iter().next().expect("one value")
                        }
                    }
                },
            };
            let name = arg.get_long().unwrap_or(id).to_string();
            options.insert(name, value);
        }
        match m.subcommand() {
            Some((name, sub_m)) => match cmd.find_subcommand(name) {
                Some(sub) => {
                    names.push(name.to_string());
                    cmd = sub;
                    m = sub_m;
                }
                None => break,
            },
            None => break,
        }
    }
    let mut settings = Map::new();
    if !names.is_empty() {
        settings.insert("subcommand".into(), Value::String(names.join(" ")));
    }
    settings.insert("options".into(), Value::Object(options));
    Value::Object(settings)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn formats_utc_times_as_iso_8601() {
        let at = |s| utc_iso8601(UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01T00:00:00Z");
        assert_eq!(at(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(at(1_738_324_799), "2025-01-31T11:59:59Z");
        assert_eq!(at(4_107_542_400), "2100-03-01T00:00:00Z");
    }

    #[test]
    fn reads_the_cpu_model_name() {
        let text = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R)\n";
        assert_eq!(cpu_model_of(text).as_deref(), Some("Intel(R) Xeon(R)"));
        assert_eq!(cpu_model_of("processor : 0\n"), None);
    }

    #[test]
    fn start_names_the_tool_the_build_and_the_time() {
        let r = RunRecord::start("spl-test", "9.9.9");
        assert_eq!((r.tool.as_str(), r.version.as_str()), ("spl-test", "9.9.9"));
        assert_eq!(r.format, FORMAT);
        assert!(!r.git_commit.is_empty() && !r.rustc.is_empty());
        assert!(
            r.rustc.starts_with("rustc ") || r.rustc == "unknown",
            "{}",
            r.rustc
        );
        assert!(r.started_utc.ends_with('Z') && r.started_utc.len() == 20);
        assert!(!r.command.is_empty());
        assert_eq!((r.tch, r.libtorch, r.device), (None, None, None));
    }

    #[test]
    fn resolved_settings_join_the_options() {
        let mut r = RunRecord::start("t", "0")
            .with_settings(serde_json::json!({"options": {"ds": "10"}}))
            .with_device("cpu");
        r.resolve("threads", 4);
        r.resolve("precision", "fp32");
        assert_eq!(r.settings["options"]["ds"], "10");
        assert_eq!(r.settings["resolved"]["threads"], 4);
        assert_eq!(r.settings["resolved"]["precision"], "fp32");
        let mut bare = RunRecord::start("t", "0").with_settings(Value::Null);
        bare.resolve("threads", 1);
        assert_eq!(bare.settings["resolved"]["threads"], 1);
    }

    #[test]
    fn round_trips_through_a_tool_output() {
        let r = RunRecord::start("spl-eval", "0.1.0").with_command(vec!["spl-eval".into()]);
        let mut out = serde_json::json!({"provenance": {}});
        r.insert_into(&mut out);
        assert_eq!(RunRecord::from_output(&out), Some(r));
        assert_eq!(RunRecord::from_output(&serde_json::json!({})), None);
    }

    #[test]
    fn attach_adds_the_record_after_the_outputs_own_fields() {
        #[derive(Serialize)]
        struct Out {
            zeta: f64,
            alpha: u32,
        }
        let r = RunRecord::start("spl-eval", "0.1.0");
        let text = serde_json::to_string(&r.attach(&Out {
            zeta: 0.1,
            alpha: 2,
        }))
        .unwrap();
        assert!(
            text.starts_with(r#"{"zeta":0.1,"alpha":2,"record":{"#),
            "{text}"
        );
        let v: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(RunRecord::from_output(&v), Some(r));
    }

    #[cfg(feature = "clap")]
    #[test]
    fn options_list_every_argument_after_defaults() {
        use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
        #[derive(Parser)]
        struct Cli {
            #[arg(long, default_value_t = 3)]
            level: u32,
            #[command(subcommand)]
            sub: Sub,
        }
        #[derive(Subcommand)]
        enum Sub {
            Fit {
                #[arg(long)]
                force: bool,
                #[arg(long)]
                out: Option<String>,
                #[arg(long, value_delimiter = ',')]
                ks: Vec<u32>,
                input: String,
            },
        }
        let cmd = Cli::command();
        let m = cmd
            .clone()
            .try_get_matches_from(["t", "fit", "--ks", "1,5", "in.npy"])
            .unwrap();
        let s = options_json(&cmd, &m);
        assert!(Cli::from_arg_matches(&m).is_ok());
        assert_eq!(s["subcommand"], "fit");
        let o = &s["options"];
        assert_eq!(o["level"], "3");
        assert_eq!(o["force"], false);
        assert_eq!(o["out"], Value::Null);
        assert_eq!(o["ks"], serde_json::json!(["1", "5"]));
        assert_eq!(o["input"], "in.npy");
        assert!(o.get("help").is_none());
    }
}
