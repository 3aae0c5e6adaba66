//! The validated fusion filter as a [`Matcher`] over whole traversals, with
//! the traversals' positions.

use super::calibration::VisionCalibration;
use super::filter::FusionFilter;
use super::params::FusionParams;
use crate::difference::Gemm;
use crate::pairwise::similarity_scores;
use crate::validate;
use ndarray::{Array2, ArrayView2, ShapeBuilder};
use spl_core::{Match, MatchOutput, Matcher, Matches, Result, ScoreMatrix};

impl FusionParams {
    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Fusion> {
        self.validate()?;
        Ok(Fusion {
            params: self.clone(),
            positions: None,
            calibration: Default::default(),
            warnings: Default::default(),
        })
    }
}

/// Validated fusion filter; [`Fusion::with_positions`] gives it the
/// traversals' positions.
#[derive(Debug, Clone)]
pub struct Fusion {
    params: FusionParams,
    positions: Option<(Array2<f64>, Array2<f64>)>,
    /// The vision calibration of the last match, for the run's record.
    calibration: std::sync::Arc<std::sync::Mutex<Option<VisionCalibration>>>,
    /// The warnings of the last match ([`FusionFilter::warnings`]).
    warnings: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl Fusion {
    /// The reference's and the query's positions (`[frames × 2]`, one row
    /// per descriptor row, any planar unit); checked against the descriptors
    /// when matching.
    pub fn with_positions(mut self, reference: Array2<f64>, query: Array2<f64>) -> Result<Self> {
        spl_core::perturb::check_positions("reference positions", reference.view())?;
        spl_core::perturb::check_positions("query positions", query.view())?;
        self.positions = Some((reference, query));
        Ok(self)
    }

    /// The parameters.
    pub fn params_ref(&self) -> &FusionParams {
        &self.params
    }

    /// How the last [`Matcher::match_traversals`] set the vision
    /// signal-to-noise (`None` before any match).
    pub fn calibration(&self) -> Option<VisionCalibration> {
        *self.calibration.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The warnings of the last [`Matcher::match_traversals`]
    /// ([`FusionFilter::warnings`]; empty before any match).
    pub fn warnings(&self) -> Vec<String> {
        self.warnings
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// A streaming filter over `reference` (and its positions, when the
    /// queries will bring positions).
    pub fn filter(
        &self,
        reference: ArrayView2<f32>,
        reference_positions: Option<ArrayView2<f64>>,
    ) -> Result<FusionFilter> {
        FusionFilter::new(&self.params, reference, reference_positions)
    }
}

impl Fusion {
    /// Runs the filter over a whole query: the posterior per column and the
    /// best match per query. `similarity`: `[reference × query]` cosine
    /// similarities; `None` with vision off, or with
    /// [`FusionParams::similarity_dim`], where each frame's similarities
    /// come from `query` as [`FusionFilter::step`] computes them.
    fn run(
        &self,
        reference: ArrayView2<f32>,
        similarity: Option<ArrayView2<f32>>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        let n_query = query.nrows();
        let streamed = self.params.vision && similarity.is_none();
        let (rp, qp) = match &self.positions {
            Some((r, q)) => (Some(r.view()), Some(q.view())),
            None => (None, None),
        };
        if let Some(q) = qp {
            if q.nrows() != n_query {
                return Err(validate::param(
                    "query positions",
                    format!("{} rows", q.nrows()),
                    format!("need one row per query descriptor ({n_query})"),
                ));
            }
        }
        let mut f = FusionFilter::new(&self.params, reference, rp)?;
        *self.calibration.lock().unwrap_or_else(|e| e.into_inner()) = Some(f.calibration());
        *self.warnings.lock().unwrap_or_else(|e| e.into_inner()) = f.warnings().to_vec();
        let n = f.n_places();
        let mut scores = Array2::<f32>::zeros((n, n_query).f());
        let mut best = Vec::with_capacity(n_query);
        let mut col = vec![0f32; n];
        for t in 0..n_query {
            let pos = qp.map(|q| [q[[t, 0]], q[[t, 1]]]);
            let s = match similarity {
                Some(sim) => {
                    for (c, v) in col.iter_mut().zip(sim.column(t)) {
                        *c = *v;
                    }
                    Some(col.as_slice())
                }
                None => None,
            };
            let st = match streamed {
                true => f.step(&query.row(t).to_vec(), pos)?,
                false => f.step_similarity(s, pos)?,
            };
            for (o, p) in scores.column_mut(t).iter_mut().zip(f.posterior()) {
                *o = *p as f32;
            }
            best.push(Some(Match {
                reference: st.place,
                score: st.confidence as f32,
            }));
        }
        Ok(MatchOutput {
            scores: ScoreMatrix::new(scores),
            matches: Matches { best },
        })
    }
}

impl Matcher for Fusion {
    fn name(&self) -> String {
        match (self.params.vision, self.positions.is_some()) {
            (true, true) => "fusion".into(),
            (true, false) => "fusion-descriptors-only".into(),
            (false, _) => "fusion-positions-only".into(),
        }
    }

    fn params(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.params).expect("params serialise");
        v["positions"] = serde_json::json!(self.positions.is_some());
        v
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        if self.params.vision {
            validate::cosine_pair(reference, query)?;
        } else {
            validate::descriptor_pair(reference, query)?;
        }
        let sim = match self.params.vision && self.params.similarity_dim.is_none() {
            true => Some(similarity_scores(&Gemm::cosine(reference, query), None)),
            false => None,
        };
        self.run(reference, sim.as_ref().map(|s| s.view()), query)
    }
}
