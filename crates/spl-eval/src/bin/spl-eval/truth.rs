//! The ground truth of `spl-eval evaluate`, built from the
//! [`GroundTruthChoice`] its options make: the files it names read and
//! hashed, checked against the methods' rows and frames.

use anyhow::{bail, Context, Result};
use spl_core::RunFrames;
use spl_eval::truth::DEFAULT_TOLERANCE;
use spl_eval::{
    io, Coordinates, GroundTruth, GroundTruthChoice, InputFile, MethodInput, QueryToReference,
};
use std::path::Path;

/// What the ground truth is built for: the methods (all of one traversal
/// pair, by original frame `frames`), and `--n-reference`.
pub(crate) struct Rows<'a> {
    pub(crate) methods: &'a [MethodInput],
    pub(crate) frames: &'a RunFrames,
    pub(crate) n_reference: Option<usize>,
}

impl Rows<'_> {
    fn n_query(&self) -> usize {
        self.methods[0].matches.len()
    }

    /// The reference rows of the score matrices, when one is given.
    fn score_rows(&self) -> Option<usize> {
        self.methods
            .iter()
            .find_map(|m| m.scores.as_ref().map(|s| s.n_reference()))
    }

    /// The number of reference places of frame alignment: the score
    /// matrices', else the reference frames', else `--n-reference`, else as
    /// many as queries (a note says so).
    fn n_reference(&self, notes: &mut Vec<String>) -> Result<usize> {
        let from_scores = self
            .score_rows()
            .or(self.frames.reference.as_ref().map(Vec::len));
        Ok(match (from_scores, self.n_reference) {
            (Some(n), Some(given)) if n != given => {
                bail!("--n-reference {given} disagrees with the score matrices' {n} rows")
            }
            (Some(n), _) | (None, Some(n)) => n,
            (None, None) => {
                let n_query = self.n_query();
                notes.push(format!(
                    "no score matrix and no --n-reference: {n_query} reference places assumed (as many as queries)"
                ));
                n_query
            }
        })
    }

    /// Frame alignment of the rows; the notes say which defaults it took.
    fn frames(
        &self,
        n_reference: usize,
        tolerance: usize,
        mapping: QueryToReference,
    ) -> Result<GroundTruth> {
        Ok(GroundTruth::frames_of_rows(
            n_reference,
            self.n_query(),
            tolerance,
            mapping,
            self.frames.clone(),
        )?)
    }
}

/// The ground truth `choice` asks for; every file it reads is added to
/// `inputs`, every default it takes to `notes`.
pub(crate) fn build(
    choice: &GroundTruthChoice,
    rows: &Rows,
    inputs: &mut Vec<InputFile>,
    notes: &mut Vec<String>,
) -> Result<GroundTruth> {
    match choice {
        GroundTruthChoice::Positions {
            reference_positions,
            query_positions,
            metres,
            coordinates,
        } => by_positions(
            [reference_positions, query_positions],
            *metres,
            *coordinates,
            rows,
            inputs,
        ),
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
                None => io::read_query_map(path, rows.n_query())?,
                Some(_) => io::read_query_map_by_frame(path)?,
            };
            rows.frames(
                n_reference,
                or_default(*tolerance, notes),
                QueryToReference::Map(map),
            )
        }
        GroundTruthChoice::File { path, tolerance } => {
            let n_reference = rows.n_reference(notes)?;
            let mapping = listed_references(path, n_reference, rows, inputs)?;
            let tolerance = tolerance.unwrap_or_else(|| {
                notes.push(
                    "tolerance 0: exactly the references the --ground-truth file lists count as correct"
                        .into(),
                );
                0
            });
            rows.frames(n_reference, tolerance, mapping)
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

/// The references a `--ground-truth` file lists per query frame, checked
/// against the query's frames and the reference's last place.
fn listed_references(
    path: &Path,
    n_reference: usize,
    rows: &Rows,
    inputs: &mut Vec<InputFile>,
) -> Result<QueryToReference> {
    inputs.push(InputFile::hash("", "ground-truth", path)?);
    let frames = rows.frames;
    let n_frames = frames
        .query
        .as_ref()
        .and_then(|f| f.last().map(|&l| l + 1))
        .unwrap_or(rows.n_query());
    let mut map = io::read_ground_truth_for(path, Some(n_frames))
        .with_context(|| format!("--ground-truth {}", path.display()))?;
    if map.iter().all(Vec::is_empty) {
        bail!(
            "--ground-truth {}: lists no correct reference for any query, so nothing can be judged",
            path.display()
        );
    }
    // The reader refused any query index of n_frames or more.
    let worst = map.iter().flatten().max().copied();
    let last_ref = frames
        .reference
        .as_ref()
        .and_then(|f| f.last().copied())
        .unwrap_or(n_reference - 1);
    if let Some(r) = worst.filter(|&r| r > last_ref) {
        bail!(
            "--ground-truth {}: reference {r} is listed, but the reference's last place is {last_ref} (are the indices 1-based, or of another image list?)",
            path.display()
        );
    }
    map.resize(n_frames, Vec::new());
    Ok(QueryToReference::Map(map))
}

/// Position ground truth from `[reference, query]` positions files, one row
/// per original frame: as many as the methods' frames need, named here
/// rather than as a method's match out of range.
fn by_positions(
    [rp, qp]: [&Path; 2],
    metres: f64,
    coords: Coordinates,
    rows: &Rows,
    inputs: &mut Vec<InputFile>,
) -> Result<GroundTruth> {
    inputs.push(InputFile::hash("", "reference-positions", rp)?);
    inputs.push(InputFile::hash("", "query-positions", qp)?);
    let rpos =
        spl_core::positions::read(rp).with_context(|| format!("reading {}", rp.display()))?;
    let qpos =
        spl_core::positions::read(qp).with_context(|| format!("reading {}", qp.display()))?;
    let frames = rows.frames;
    let frames_needed = |rows: &Option<Vec<usize>>, n: Option<usize>| {
        rows.as_ref().and_then(|f| f.last().map(|l| l + 1)).or(n)
    };
    for (flag, path, pos, need, side) in [
        (
            "--ref-positions",
            rp,
            &rpos,
            frames_needed(&frames.reference, rows.score_rows()),
            "reference",
        ),
        (
            "--query-positions",
            qp,
            &qpos,
            frames_needed(&frames.query, Some(rows.n_query())),
            "query",
        ),
    ] {
        if let Some(n) = need.filter(|&n| pos.nrows() < n) {
            bail!(
                "{flag} {}: {} rows, but the methods' {side} has {n} frames (one row per frame)",
                path.display(),
                pos.nrows()
            );
        }
    }
    Ok(GroundTruth::positions_of_rows(
        rpos,
        qpos,
        metres,
        coords,
        frames.clone(),
    )?)
}
