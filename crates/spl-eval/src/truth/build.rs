//! The [`GroundTruth`] a [`GroundTruthChoice`] asks for, built for the rows
//! the methods were run on: the files it names read and hashed, and checked
//! against the methods' rows and frames. `spl-eval evaluate` and the Python
//! package (which may bring the lists and positions in memory) both build
//! theirs here.

use super::choice::{GroundTruthChoice, DEFAULT_TOLERANCE};
use crate::error::{Error, Result};
use crate::{io, Coordinates, GroundTruth, InputFile, MethodInput, QueryToReference};
use ndarray::Array2;
use spl_core::RunFrames;
use std::path::Path;

/// What the ground truth is built for: the methods' rows (all of one
/// traversal pair), their original frames, and `--n-reference`.
#[derive(Debug, Clone)]
pub struct Rows<'a> {
    /// Query rows of every method.
    pub n_query: usize,
    /// Reference rows of the score matrices, when one is given.
    pub score_rows: Option<usize>,
    pub frames: &'a RunFrames,
    /// The number of reference places given (`--n-reference`).
    pub n_reference: Option<usize>,
}

impl<'a> Rows<'a> {
    /// The rows of `methods` (at least one), by original frame `frames`.
    pub fn of(methods: &[MethodInput], frames: &'a RunFrames, n_reference: Option<usize>) -> Self {
        Rows {
            n_query: methods.first().map_or(0, |m| m.matches.len()),
            score_rows: methods
                .iter()
                .find_map(|m| m.scores.as_ref().map(|s| s.n_reference())),
            frames,
            n_reference,
        }
    }

    /// The number of reference places of frame alignment: the score
    /// matrices', else the reference frames', else `--n-reference`, else as
    /// many as queries (a note says so).
    pub fn n_reference(&self, notes: &mut Vec<String>) -> Result<usize> {
        let from_scores = self
            .score_rows
            .or(self.frames.reference.as_ref().map(Vec::len));
        Ok(match (from_scores, self.n_reference) {
            (Some(n), Some(given)) if n != given => {
                return Err(Error::Input(format!(
                    "--n-reference {given} disagrees with the score matrices' {n} rows"
                )))
            }
            (Some(n), _) | (None, Some(n)) => n,
            (None, None) => {
                let n_query = self.n_query;
                notes.push(format!(
                    "no score matrix and no --n-reference: {n_query} reference places assumed (as many as queries)"
                ));
                n_query
            }
        })
    }

    /// Frame alignment of the rows.
    fn frames(
        &self,
        n_reference: usize,
        tolerance: usize,
        mapping: QueryToReference,
    ) -> Result<GroundTruth> {
        GroundTruth::frames_of_rows(
            n_reference,
            self.n_query,
            tolerance,
            mapping,
            self.frames.clone(),
        )
    }

    /// Query frames a per-frame list must cover: up to the last query row's
    /// frame.
    pub fn query_frames(&self) -> usize {
        self.frames
            .query
            .as_ref()
            .and_then(|f| f.last().map(|&l| l + 1))
            .unwrap_or(self.n_query)
    }
}

/// The ground truth `choice` asks for; every file it reads is added to
/// `inputs`, every default it takes to `notes`.
pub fn build(
    choice: &GroundTruthChoice,
    rows: &Rows,
    inputs: &mut Vec<InputFile>,
    notes: &mut Vec<String>,
) -> Result<GroundTruth> {
    match choice {
        GroundTruthChoice::Positions {
            reference_positions: rp,
            query_positions: qp,
            metres,
            coordinates,
        } => {
            inputs.push(InputFile::hash("", "reference-positions", rp)?);
            inputs.push(InputFile::hash("", "query-positions", qp)?);
            let read = |p: &Path| {
                spl_core::positions::read(p)
                    .map_err(|e| Error::Input(format!("reading {}: {e}", p.display())))
            };
            let names = [
                format!("--ref-positions {}", rp.display()),
                format!("--query-positions {}", qp.display()),
            ];
            by_positions([read(rp)?, read(qp)?], names, *metres, *coordinates, rows)
        }
        GroundTruthChoice::Frames {
            tolerance,
            query_offset,
        } => {
            let n_reference = rows.n_reference(notes)?;
            let mapping = match *query_offset {
                0 => QueryToReference::Identity,
                offset => QueryToReference::Offset(offset),
            };
            rows.frames(n_reference, or_default(*tolerance, notes), mapping)
        }
        GroundTruthChoice::QueryMap { path, tolerance } => {
            let n_reference = rows.n_reference(notes)?;
            inputs.push(InputFile::hash("", "query-map", path)?);
            // Keyed by original query frame; when frames were skipped their
            // number is not known, so any frame index is accepted.
            let map = match &rows.frames.query {
                None => io::read_query_map(path, rows.n_query)?,
                Some(_) => io::read_query_map_by_frame(path)?,
            };
            rows.frames(
                n_reference,
                or_default(*tolerance, notes),
                QueryToReference::Map(map),
            )
        }
        GroundTruthChoice::File { path, tolerance } => {
            inputs.push(InputFile::hash("", "ground-truth", path)?);
            let what = format!("--ground-truth {}", path.display());
            let map = io::read_ground_truth_for(path, Some(rows.query_frames()))
                .map_err(|e| Error::Input(format!("{what}: {e}")))?;
            listed(map, &what, *tolerance, rows, notes)
        }
    }
}

/// The tolerance given, else [`DEFAULT_TOLERANCE`] with a note saying so.
fn or_default(tolerance: Option<usize>, notes: &mut Vec<String>) -> usize {
    tolerance.unwrap_or_else(|| {
        notes.push(format!(
            "no --tolerance given: a match counts as correct within the default \
             {DEFAULT_TOLERANCE} frames"
        ));
        DEFAULT_TOLERANCE
    })
}

/// Frame ground truth from the correct references of each query frame
/// (`map[j]`, as a `--ground-truth` file lists them; `what` names the list
/// in errors), checked against the query's frames and the reference's last
/// place. Exactly the listed references are correct unless `tolerance`
/// widens each (`None`: 0, with a note).
pub fn listed(
    mut map: Vec<Vec<usize>>,
    what: &str,
    tolerance: Option<usize>,
    rows: &Rows,
    notes: &mut Vec<String>,
) -> Result<GroundTruth> {
    let n_reference = rows.n_reference(notes)?;
    let n_frames = rows.query_frames();
    if map.len() > n_frames {
        return Err(Error::Input(format!(
            "{what}: lists {} query frames, but the query has {n_frames}",
            map.len()
        )));
    }
    if map.iter().all(Vec::is_empty) {
        return Err(Error::Input(format!(
            "{what}: lists no correct reference for any query, so nothing can be judged"
        )));
    }
    let worst = map.iter().flatten().max().copied();
    let last_ref = rows
        .frames
        .reference
        .as_ref()
        .and_then(|f| f.last().copied())
        .unwrap_or(n_reference.saturating_sub(1));
    if let Some(r) = worst.filter(|&r| r > last_ref) {
        return Err(Error::Input(format!(
            "{what}: reference {r} is listed, but the reference's last place is {last_ref} (are the indices 1-based, or of another image list?)"
        )));
    }
    map.resize(n_frames, Vec::new());
    let tolerance = tolerance.unwrap_or_else(|| {
        notes.push(
            "tolerance 0: exactly the references the --ground-truth file lists count as correct"
                .into(),
        );
        0
    });
    rows.frames(n_reference, tolerance, QueryToReference::Map(map))
}

/// Position ground truth from `[reference, query]` positions, one row per
/// original frame (`names` say where each came from, for errors): as many
/// as the methods' frames need, named here rather than as a method's match
/// out of range.
pub fn by_positions(
    [rpos, qpos]: [Array2<f64>; 2],
    names: [String; 2],
    metres: f64,
    coords: Coordinates,
    rows: &Rows,
) -> Result<GroundTruth> {
    let frames = rows.frames;
    let frames_needed = |rows: &Option<Vec<usize>>, n: Option<usize>| {
        rows.as_ref().and_then(|f| f.last().map(|l| l + 1)).or(n)
    };
    for (name, pos, need, side) in [
        (
            &names[0],
            &rpos,
            frames_needed(&frames.reference, rows.score_rows),
            "reference",
        ),
        (
            &names[1],
            &qpos,
            frames_needed(&frames.query, Some(rows.n_query)),
            "query",
        ),
    ] {
        if let Some(n) = need.filter(|&n| pos.nrows() < n) {
            return Err(Error::Input(format!(
                "{name}: {} rows, but the methods' {side} has {n} frames (one row per frame)",
                pos.nrows()
            )));
        }
    }
    GroundTruth::positions_of_rows(rpos, qpos, metres, coords, frames.clone())
}
