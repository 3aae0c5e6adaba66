//! What differs between two resume fingerprints, field by field, named by
//! the fingerprint's dotted paths (`params.adam.lr`). A caller with options
//! of its own renames the fields for its users (`spl-train` names its flags).

use serde_json::Value;

/// One setting or input whose value differs between a checkpoint's
/// fingerprint and this run's; shown as `FIELD differs: OLD in the
/// checkpoint, NEW now`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDifference {
    /// The fingerprint's dotted path (`params.adam.lr`); `fingerprint` for
    /// the whole when only a value's type changed.
    pub field: String,
    /// The value in the checkpoint (`none` where it has none).
    pub old: String,
    /// This run's value (`none` where it has none).
    pub new: String,
}

impl std::fmt::Display for FieldDifference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} differs: {} in the checkpoint, {} now",
            self.field, self.old, self.new
        )
    }
}

/// What differs between a checkpoint's resume fingerprint (`old`) and this
/// run's (`new`): one difference per differing leaf, in path order; never
/// empty when `old != new`.
pub fn fingerprint_differences(old: &Value, new: &Value) -> Vec<FieldDifference> {
    let mut out = Vec::new();
    diff_into("", Some(old), Some(new), &mut out);
    if out.is_empty() {
        // Equal leaves, unequal values: only a type change can do this.
        out.push(FieldDifference {
            field: "fingerprint".into(),
            old: old.to_string(),
            new: new.to_string(),
        });
    }
    out
}

fn diff_into(path: &str, old: Option<&Value>, new: Option<&Value>, out: &mut Vec<FieldDifference>) {
    if let (Some(Value::Object(a)), Some(Value::Object(b))) = (old, new) {
        let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        for k in keys {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            diff_into(&p, a.get(k), b.get(k), out);
        }
        return;
    }
    if old != new {
        let show = |v: Option<&Value>| match v {
            None | Some(Value::Null) => "none".to_string(),
            Some(Value::String(s)) => s.clone(),
            Some(v) => v.to_string(),
        };
        out.push(FieldDifference {
            field: path.to_string(),
            old: show(old),
            new: show(new),
        });
    }
}
