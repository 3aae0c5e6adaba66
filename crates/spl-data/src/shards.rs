//! `spl-data merge`: joins the descriptor files of `spl-extract --shard I/N`
//! (`0/N` … `N−1/N`, contiguous slices of one image list) into the file an
//! unsharded `spl-extract` run writes.
//!
//! It reads only the shards' `.npy` files and their JSON sidecars (format
//! `spl-descriptors/1` with a `"shard"` object: `index`, `count`,
//! `first_frame`, `last_frame`, `list_len`, `list_sha256`), so joining needs
//! no libtorch and this crate stays free of `spl-encoder`. Before writing
//! anything it checks that the shards are of one list split into one number
//! of shards, every shard present once, their slices end to end over every
//! frame (no overlap, no gap), made with the same weights, preprocessing,
//! precision, descriptor width and spl version, and that each file's rows
//! agree with its sidecar; every error names the file and what is wrong.
//!
//! The output is the concatenated rows (`spl_core::npy::write_f32`, as
//! `spl-extract` writes them, so equal byte for byte to an unsharded run's
//! on the same kind of machine) and a sidecar meaning what an unsharded
//! run's means: the images, `frames` (already indices in the whole list)
//! and skipped images of all shards in order, the shared weights and
//! settings; `device` and `precision_reason` list each distinct value;
//! `timings` add the shards' up; `merged_from` keeps each shard's file,
//! sha256, shard, device, runtime, timings and run record. Both files are
//! written atomically (temporary file, then rename).

use crate::error::{Error, Result};
use serde::Deserialize;
use serde_json::{json, Value};
use spl_core::frames::{sidecar_path, SIDECAR_FORMAT};
use std::path::{Path, PathBuf};

/// The `"shard"` object of a shard's sidecar (written by `spl-extract
/// --shard`, `spl_encoder::shard::ShardRecord`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct ShardRecord {
    pub index: usize,
    pub count: usize,
    pub first_frame: usize,
    pub last_frame: usize,
    pub list_len: usize,
    pub list_sha256: String,
}

/// One shard: its files, sidecar and rows.
struct Part {
    npy: PathBuf,
    side: Value,
    shard: ShardRecord,
    frames: Vec<usize>,
    rows: ndarray::Array2<f32>,
}

/// What [`merge`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Merged {
    pub shards: usize,
    pub rows: usize,
    pub dim: usize,
    pub skipped: usize,
}

fn bad(path: &Path, reason: impl Into<String>) -> Error {
    Error::layout(path, reason)
}

/// Frames `a..=b` as people read them.
fn span(a: usize, b: usize) -> String {
    if a == b {
        format!("frame {a}")
    } else {
        format!("frames {a} to {b}")
    }
}

/// Reads one shard (`npy` and its sidecar) and checks it on its own.
fn read_part(npy: &Path) -> Result<Part> {
    let sp = sidecar_path(npy);
    let text = std::fs::read_to_string(&sp).map_err(|e| {
        bad(
            npy,
            format!("cannot read its sidecar {}: {e}", sp.display()),
        )
    })?;
    let side: Value =
        serde_json::from_str(&text).map_err(|e| bad(&sp, format!("not a JSON sidecar: {e}")))?;
    if side["format"] != SIDECAR_FORMAT {
        return Err(bad(
            &sp,
            format!("not an spl-extract sidecar (format {SIDECAR_FORMAT:?} expected)"),
        ));
    }
    let shard: ShardRecord = match side.get("shard") {
        None | Some(Value::Null) => {
            return Err(bad(
                &sp,
                "no \"shard\": this file was not written by spl-extract --shard I/N",
            ))
        }
        Some(v) => serde_json::from_value(v.clone())
            .map_err(|e| bad(&sp, format!("\"shard\" is not a shard record: {e}")))?,
    };
    let frames: Vec<usize> = serde_json::from_value(side["frames"].clone()).map_err(|e| {
        bad(
            &sp,
            format!("\"frames\" is not a list of frame indices: {e}"),
        )
    })?;
    let rows = spl_core::npy::read_f32_2d(npy)?;
    let n = |k: &str| side[k].as_u64().map(|v| v as usize);
    if n("rows") != Some(rows.nrows()) || frames.len() != rows.nrows() {
        return Err(bad(
            npy,
            format!(
                "{} rows, but its sidecar says {} rows and lists {} frames",
                rows.nrows(),
                side["rows"],
                frames.len()
            ),
        ));
    }
    if rows.nrows() > 0 && n("dim") != Some(rows.ncols()) {
        return Err(bad(
            npy,
            format!(
                "{} columns, but its sidecar says dim {}",
                rows.ncols(),
                side["dim"]
            ),
        ));
    }
    check_shard_frames(&sp, &shard, &frames, &side)?;
    Ok(Part {
        npy: npy.to_path_buf(),
        side,
        shard,
        frames,
        rows,
    })
}

/// A shard's own consistency: its slice within its list, its rows' frames
/// increasing inside the slice, and each frame of the slice a row or a
/// skipped image.
fn check_shard_frames(sp: &Path, s: &ShardRecord, frames: &[usize], side: &Value) -> Result<()> {
    if s.count == 0 || s.index >= s.count {
        return Err(bad(
            sp,
            format!("shard {}/{} is not a shard", s.index, s.count),
        ));
    }
    if s.first_frame > s.last_frame || s.last_frame >= s.list_len {
        return Err(bad(
            sp,
            format!(
                "shard {}/{}: {} do not lie in a list of {} images",
                s.index,
                s.count,
                span(s.first_frame, s.last_frame),
                s.list_len
            ),
        ));
    }
    spl_core::frames::check_frames(frames, frames.len()).map_err(|e| bad(sp, e))?;
    if let Some(f) = frames
        .iter()
        .find(|&&f| f < s.first_frame || f > s.last_frame)
    {
        return Err(bad(
            sp,
            format!(
                "a row of frame {f}, outside the shard's {}",
                span(s.first_frame, s.last_frame)
            ),
        ));
    }
    let skipped = side["skipped"].as_array().map_or(0, |a| a.len());
    let slice = s.last_frame - s.first_frame + 1;
    if frames.len() + skipped != slice {
        return Err(bad(
            sp,
            format!(
                "{} rows and {skipped} skipped image(s) for the {slice} images of {}",
                frames.len(),
                span(s.first_frame, s.last_frame)
            ),
        ));
    }
    Ok(())
}

/// The sidecar's weights without the paths of the machine that read them.
fn weights_key(side: &Value) -> Value {
    let mut w = side["weights"].clone();
    if let Some(o) = w.as_object_mut() {
        o.remove("file");
        o.remove("manifest");
        o.remove("sha256");
    }
    w
}

/// Checks that `p` was made as `first` was: one list, one split, the same
/// weights and settings.
fn check_same(first: &Part, p: &Part) -> Result<()> {
    let (a, b) = (&first.shard, &p.shard);
    let other = first.npy.display();
    if (a.list_sha256.as_str(), a.list_len) != (b.list_sha256.as_str(), b.list_len) {
        return Err(bad(
            &p.npy,
            format!(
                "a shard of a different image list than {other}: {} images, list sha256 {}, \
                 where {other} has {} images, list sha256 {}",
                b.list_len, b.list_sha256, a.list_len, a.list_sha256
            ),
        ));
    }
    if a.count != b.count {
        return Err(bad(
            &p.npy,
            format!(
                "shard {}/{}, but {other} is shard {}/{}: the shards of one split share N",
                b.index, b.count, a.index, a.count
            ),
        ));
    }
    let sha = |s: &Value| s["weights"]["sha256"].clone();
    if sha(&first.side) != sha(&p.side) {
        return Err(bad(
            &p.npy,
            format!(
                "extracted with different weights: sha256 {}, where {other} has {}",
                sha(&p.side),
                sha(&first.side)
            ),
        ));
    }
    for (what, key) in [
        (
            "weights (model or its options)",
            weights_key as fn(&Value) -> Value,
        ),
        ("preprocessing", |s: &Value| s["preprocessing"].clone()),
        ("precision", |s: &Value| s["precision"].clone()),
        ("dtype", |s: &Value| s["dtype"].clone()),
        ("spl version", |s: &Value| s["spl_version"].clone()),
    ] {
        let (x, y) = (key(&first.side), key(&p.side));
        if x != y {
            return Err(bad(
                &p.npy,
                format!("different {what}: {y}, where {other} has {x}"),
            ));
        }
    }
    let width = |q: &Part| (q.rows.nrows() > 0).then(|| q.rows.ncols());
    if let (Some(x), Some(y)) = (width(first), width(p)) {
        if x != y {
            return Err(bad(
                &p.npy,
                format!("descriptors of {y} columns, where {other} has {x}"),
            ));
        }
    }
    Ok(())
}

/// Orders the shards by number and checks that each of `0..N` is there
/// once and that their slices cover the list end to end.
fn check_cover(parts: &mut [Part]) -> Result<()> {
    parts.sort_by_key(|p| p.shard.index);
    let count = parts[0].shard.count;
    let len = parts[0].shard.list_len;
    for w in parts.windows(2) {
        if w[0].shard.index == w[1].shard.index {
            return Err(bad(
                &w[1].npy,
                format!(
                    "shard {}/{count} given twice: {} and {}",
                    w[1].shard.index,
                    w[0].npy.display(),
                    w[1].npy.display()
                ),
            ));
        }
    }
    let have: Vec<usize> = parts.iter().map(|p| p.shard.index).collect();
    let missing: Vec<String> = (0..count)
        .filter(|k| !have.contains(k))
        .map(|k| format!("{k}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(bad(
            &parts[0].npy,
            format!(
                "missing shard(s) {} of {count} (given: {}); every shard 0/{count} to {}/{count} \
                 is needed",
                missing.join(", "),
                have.iter()
                    .map(|k| k.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                count - 1
            ),
        ));
    }
    let mut next = 0;
    let mut prev: Option<&Part> = None;
    for p in parts.iter() {
        let s = &p.shard;
        if s.first_frame > next {
            return Err(bad(
                &p.npy,
                format!(
                    "a gap: no shard has {} (this shard {}/{count} starts at frame {}{})",
                    span(next, s.first_frame - 1),
                    s.index,
                    s.first_frame,
                    prev.map(|q| format!(
                        ", {} ends at frame {}",
                        q.npy.display(),
                        q.shard.last_frame
                    ))
                    .unwrap_or_default()
                ),
            ));
        }
        if s.first_frame < next {
            let q = prev.expect("the first shard cannot start before frame 0");
            return Err(bad(
                &p.npy,
                format!(
                    "overlapping rows: its {} and the {} of {} share {}",
                    span(s.first_frame, s.last_frame),
                    span(q.shard.first_frame, q.shard.last_frame),
                    q.npy.display(),
                    span(s.first_frame, (next - 1).min(s.last_frame))
                ),
            ));
        }
        next = s.last_frame + 1;
        prev = Some(p);
    }
    if next != len {
        let last = &parts[parts.len() - 1];
        return Err(bad(
            &last.npy,
            format!(
                "a gap: no shard has {} (the list has {len} images; the last shard ends at frame {})",
                span(next, len - 1),
                next - 1
            ),
        ));
    }
    Ok(())
}

/// Each distinct value of `key` among the shards, joined by `; ` (one value
/// when all agree).
fn distinct(parts: &[Part], key: &str) -> Value {
    let mut seen: Vec<String> = Vec::new();
    for p in parts {
        let v = match &p.side[key] {
            Value::String(s) => s.clone(),
            v => v.to_string(),
        };
        if !seen.contains(&v) {
            seen.push(v);
        }
    }
    Value::String(seen.join("; "))
}

/// The shards' timings added up (`images_per_second` over their summed
/// seconds).
fn timings(parts: &[Part]) -> Value {
    let sum = |k: &str| -> f64 {
        parts
            .iter()
            .map(|p| p.side["timings"][k].as_f64().unwrap_or(0.0))
            .sum()
    };
    let count = |k: &str| -> u64 {
        parts
            .iter()
            .map(|p| p.side["timings"][k].as_u64().unwrap_or(0))
            .sum()
    };
    let (seconds, images) = (sum("seconds_total"), count("images_this_run"));
    json!({
        "seconds_total": seconds,
        "seconds_decode": sum("seconds_decode"),
        "seconds_network": sum("seconds_network"),
        "images_this_run": images,
        "images_per_second": if seconds > 0.0 { images as f64 / seconds } else { 0.0 },
        "resumed_batches": count("resumed_batches"),
        "recomputed_batches": count("recomputed_batches"),
        "summed_over": "the shards (seconds are machine-seconds)",
    })
}

/// The merged sidecar of the ordered, checked `parts`, for descriptors `out`
/// of `rows` rows and `dim` columns.
fn merged_sidecar(
    parts: &[Part],
    out: &Path,
    dim: usize,
    record: Option<spl_core::record::RunRecord>,
) -> Result<Value> {
    let cat = |key: &str| -> Value {
        Value::Array(
            parts
                .iter()
                .flat_map(|p| p.side[key].as_array().cloned().unwrap_or_default())
                .collect(),
        )
    };
    let frames: Vec<usize> = parts.iter().flat_map(|p| p.frames.clone()).collect();
    let mut from = Vec::new();
    for p in parts {
        from.push(json!({
            "descriptors": p.npy.display().to_string(),
            "sha256": spl_core::sha256_file(&p.npy)?,
            "shard": p.side["shard"],
            "device": p.side["device"],
            "precision_reason": p.side["precision_reason"],
            "runtime": p.side["runtime"],
            "timings": p.side["timings"],
            "record": p.side["record"],
        }));
    }
    let mut side = parts[0].side.clone();
    let o = side.as_object_mut().expect("a sidecar is an object");
    o.remove("shard");
    o.remove("record");
    let name = out.file_name().unwrap_or_default().to_string_lossy();
    o.insert("descriptors".into(), json!(name));
    o.insert("rows".into(), json!(frames.len()));
    o.insert("dim".into(), json!(dim));
    o.insert("images".into(), cat("images"));
    o.insert("frames".into(), json!(frames));
    o.insert("skipped".into(), cat("skipped"));
    o.insert("device".into(), distinct(parts, "device"));
    o.insert(
        "precision_reason".into(),
        distinct(parts, "precision_reason"),
    );
    let runtimes: Vec<&Value> = parts.iter().map(|p| &p.side["runtime"]).collect();
    if runtimes.iter().any(|r| *r != runtimes[0]) {
        o.insert("runtime".into(), json!("per shard: see merged_from"));
    }
    o.insert("timings".into(), timings(parts));
    o.insert("merged_from".into(), Value::Array(from));
    if let Some(r) = record {
        o.insert(spl_core::record::FIELD.into(), r.to_value());
    }
    Ok(side)
}

/// Joins the shard descriptor files `inputs` (any order) into `out` and
/// its sidecar, after every check of the module docs; neither output is
/// replaced unless `force`. `record` (the merge's own run record) goes into
/// the sidecar.
pub fn merge(
    inputs: &[PathBuf],
    out: &Path,
    force: bool,
    record: Option<spl_core::record::RunRecord>,
) -> Result<Merged> {
    if inputs.is_empty() {
        return Err(Error::param(
            "shards",
            "none",
            "give the shards' .npy files",
        ));
    }
    if out.extension().is_none_or(|e| e != "npy") {
        return Err(bad(out, "the merged descriptor file must end in .npy"));
    }
    let out_side = sidecar_path(out);
    for p in [out, out_side.as_path()] {
        if !force && p.exists() {
            return Err(bad(p, "exists; pass --force to overwrite"));
        }
        if inputs.iter().any(|i| i == p || sidecar_path(i) == p) {
            return Err(bad(p, "is one of the shards being merged"));
        }
    }
    let mut parts = inputs
        .iter()
        .map(|p| read_part(p))
        .collect::<Result<Vec<_>>>()?;
    for p in &parts[1..] {
        check_same(&parts[0], p)?;
    }
    check_cover(&mut parts)?;
    let dim = parts
        .iter()
        .find(|p| p.rows.nrows() > 0)
        .map(|p| p.rows.ncols());
    let Some(dim) = dim else {
        return Err(bad(
            &parts[0].npy,
            "every image of every shard was skipped as unreadable; nothing to write",
        ));
    };
    let views: Vec<_> = parts
        .iter()
        .filter(|p| p.rows.nrows() > 0)
        .map(|p| p.rows.view())
        .collect();
    let all = ndarray::concatenate(ndarray::Axis(0), &views).expect("checked: one width");
    let side = merged_sidecar(&parts, out, dim, record)?;
    spl_core::npy::write_f32(out, &all)?;
    let text = serde_json::to_string_pretty(&side).expect("JSON");
    spl_core::write_atomic(&out_side, |w| w.write_all(text.as_bytes()))?;
    Ok(Merged {
        shards: parts.len(),
        rows: all.nrows(),
        dim,
        skipped: side["skipped"].as_array().map_or(0, |a| a.len()),
    })
}
