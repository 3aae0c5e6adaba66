//! Relocalisation: the query cut into pieces played out of order, so that
//! it starts mid-route and jumps to another part of the route at every new
//! piece (a robot put down elsewhere, carried, or back from a tunnel), and
//! every method's AUC against the number of pieces and the frames each needs
//! to relocalise after each jump (`spl-eval evaluate --jumps`). A sweep like the
//! others (`spl-perturb --pieces N`): the learned models, the classical
//! methods and the methods that read positions run again on each cut query,
//! whose `query_map.csv` keeps the ground truth. Added as issue 30 asks of a
//! new kind of sweep: this file, and one line in a dataset's list of kinds.

use crate::sweep::Kind;
use crate::tools::Perturbation;

/// The relocalisation sweep at `pieces` (1: the query in order).
pub(crate) fn kind(pieces: Vec<f64>) -> Kind {
    Kind {
        key: "pieces",
        x_label: "query cut into pieces played out of order (it starts mid-route and jumps pieces − 1 times)".into(),
        levels: pieces,
        at: |n| Perturbation::Pieces { count: n as usize },
        resamples: true,
        identity: Some(1.0),
        seed: 4,
        jumps: true,
    }
}
