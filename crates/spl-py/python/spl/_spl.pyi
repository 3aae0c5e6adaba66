# Type stubs of spl's native module. The defaults shown are the CLI's
# (`spl-match <method> --help`); passing None, or leaving an option out,
# takes the library's default, which is the same (tests/test_stubs.py checks).
import os
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike2 = npt.ArrayLike
Traversal = Union[npt.ArrayLike, str, os.PathLike]
"""A [frames x dim] array (any real dtype, used as float32), or an image folder (pixel front-end)."""
PathLike = Union[str, os.PathLike]

class SplError(ValueError):
    """An input or parameter spl cannot use; the message is the CLI's."""

def threads() -> int:
    """Worker threads of spl's parallel work (RAYON_NUM_THREADS, else all cores)."""

class Matches:
    """Best match per query, with the score matrix. Immutable; arrays are copies."""

    def __init__(
        self,
        best: Sequence[int],
        confidence: Sequence[float],
        scores: Optional[ArrayLike2] = None,
        method: str = "user",
    ) -> None: ...
    @property
    def best(self) -> npt.NDArray[np.int64]:
        """Reference index of each query's best match; -1 where unscored."""
    @property
    def confidence(self) -> npt.NDArray[np.float64]:
        """Confidence of each best match (higher = more confident); NaN where unscored."""
    @property
    def scores(self) -> Optional[npt.NDArray[np.float32]]:
        """[reference x query] scores, higher = better, NaN columns unscored (read-only)."""
    @property
    def method(self) -> str: ...
    @property
    def params(self) -> dict:
        """The validated parameters, as spl-match's run.json records them."""
    @property
    def warnings(self) -> List[str]: ...
    @property
    def confidence_meaning(self) -> str: ...
    def __len__(self) -> int: ...

def pixels(
    folder: PathLike,
    *,
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> npt.NDArray[np.float32]:
    """OpenSeqSLAM's pixel front-end on a folder: [frames x (height*width)] rows."""

def pairwise(
    reference: Optional[Traversal] = None,
    query: Optional[Traversal] = None,
    *,
    metric: str = "cosine",
    matrix: Optional[ArrayLike2] = None,
    matrix_kind: str = "difference",
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """Single-frame matching: metric "cosine" or "l2" (negative distance)."""

def seqslam(
    reference: Optional[Traversal] = None,
    query: Optional[Traversal] = None,
    *,
    ds: int = 10,
    vmin: float = 0.8,
    vmax: float = 1.2,
    r_window: int = 10,
    window: str = "centred",
    difference: Optional[str] = None,
    no_contrast: bool = False,
    contrast_r: int = 10,
    matrix: Optional[ArrayLike2] = None,
    matrix_kind: str = "difference",
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """SeqSLAM exactly as OpenSeqSLAM. difference: "sad" (default; warns on
    descriptors), "cosine" or "l2". window: "centred" or "causal".
    confidence is 1 - OpenSeqSLAM's ratio."""

def delta(
    reference: Traversal,
    query: Traversal,
    *,
    l: int = 16,
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """Delta Descriptors (sequence length l, even), matched by cosine similarity."""

def hmm(
    reference: Optional[Traversal] = None,
    query: Optional[Traversal] = None,
    *,
    length: int = 10,
    min_step: int = 0,
    max_step: int = 2,
    p_advance: float = 0.88,
    no_place_prior: bool = False,
    r_window: int = 10,
    difference: Optional[str] = None,
    no_contrast: bool = False,
    contrast_r: int = 10,
    matrix: Optional[ArrayLike2] = None,
    matrix_kind: str = "difference",
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """HMM after Hansen & Browning 2014: Viterbi over the last `length` frames."""

def able(
    reference: Optional[Traversal] = None,
    query: Optional[Traversal] = None,
    *,
    length: int = 10,
    distance: str = "hamming",
    matrix: Optional[ArrayLike2] = None,
    matrix_kind: str = "difference",
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """ABLE: distance of the concatenated descriptors of the last `length` frames."""

def opr(
    reference: Optional[Traversal] = None,
    query: Optional[Traversal] = None,
    *,
    fan_out: int = 5,
    expansion_rate: float = 0.7,
    non_match_cost: float = 6.0,
    output: str = "final-path",
    matrix: Optional[ArrayLike2] = None,
    matrix_kind: str = "similarity",
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """OPR (Vysotska & Stachniss 2016): lazy best-first search, node cost 1/cosine."""

def vpr(
    reference: Traversal,
    query: Traversal,
    *,
    fan_out: int = 5,
    expansion_rate: float = 0.7,
    non_match_cost: float = 3.7,
    lost_window: int = 5,
    lost_ratio: float = 0.8,
    candidate_fraction: float = 0.7,
    output: str = "final-path",
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """VPR (Vysotska & Stachniss 2017): OPR's search, relocalising by hashing when lost."""

def ism(
    reference: Optional[Traversal] = None,
    query: Optional[Traversal] = None,
    *,
    fan_out: int = 5,
    non_matching_cost: float = 6.0,
    fan_out_window: str = "reference",
    matrix: Optional[ArrayLike2] = None,
    matrix_kind: str = "difference",
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """ISM (Vysotska et al. 2015): shortest path over the whole query (offline)."""

def mcn(
    reference: Traversal,
    query: Traversal,
    *,
    projection_dim: int = 4096,
    sparsity: float = 0.25,
    cells_per_column: int = 32,
    connections_per_column: int = 200,
    min_column_activity: float = 0.75,
    columns_per_pattern: int = 50,
    max_active_columns: int = 100,
    prob_additional_connection: float = 0.05,
    ties: str = "include",
    projection: str = "hadamard",
    seed: int = 0,
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """MCN (Neubert, Schubert & Protzel 2019): a minicolumn network on sLSBH codes."""

def fusion(
    reference: Traversal,
    query: Traversal,
    *,
    reference_positions: Optional[Union[ArrayLike2, PathLike]] = None,
    query_positions: Optional[Union[ArrayLike2, PathLike]] = None,
    no_vision: bool = False,
    vision_outlier: float = 0.5,
    vision_factors: Sequence[float] = (0.5, 0.25, 0.125),
    vision_snr: Optional[float] = None,
    sigma_steps: Sequence[float] = (0.1, 0.5, 2, 8, 32),
    position_outlier: float = 0.05,
    speeds: Sequence[float] = (0.5, 1, 2),
    speed_prior: Sequence[float] = (0.1, 0.8, 0.1),
    jump: float = 1e-3,
    forget: float = 0.99,
    confidence_radius: int = 2,
    hub_frames: float = 10,
    similarity_dim: Optional[int] = None,
    rescore: int = 64,
    resize: Optional[Tuple[int, int]] = None,
    patch: int = 8,
    no_patch_norm: bool = False,
) -> Matches:
    """The fusion filter of vision and positions (not in the paper); causal.
    scores: the posterior per query; confidence: its mass within
    +-confidence_radius places of the best match."""

class FusionFilter:
    """The fusion filter fed one query frame at a time (options as spl.fusion)."""

    def __init__(
        self,
        reference: ArrayLike2,
        *,
        reference_positions: Optional[Union[ArrayLike2, PathLike]] = None,
        no_vision: bool = False,
        vision_outlier: float = 0.5,
        vision_factors: Sequence[float] = (0.5, 0.25, 0.125),
        vision_snr: Optional[float] = None,
        sigma_steps: Sequence[float] = (0.1, 0.5, 2, 8, 32),
        position_outlier: float = 0.05,
        speeds: Sequence[float] = (0.5, 1, 2),
        speed_prior: Sequence[float] = (0.1, 0.8, 0.1),
        jump: float = 1e-3,
        forget: float = 0.99,
        confidence_radius: int = 2,
        hub_frames: float = 10,
        similarity_dim: Optional[int] = None,
        rescore: int = 64,
    ) -> None: ...
    def step(
        self, descriptor: npt.ArrayLike, position: Optional[Tuple[float, float]] = None
    ) -> Tuple[int, float]:
        """One query frame: returns (place, confidence)."""
    def step_similarity(
        self,
        similarity: Optional[npt.ArrayLike],
        position: Optional[Tuple[float, float]] = None,
    ) -> Tuple[int, float]:
        """One query frame from its cosine similarity to every reference place."""
    @property
    def posterior(self) -> npt.NDArray[np.float64]: ...
    @property
    def model_weights(self) -> npt.NDArray[np.float64]: ...
    @property
    def n_places(self) -> int: ...
    @property
    def mu_ref(self) -> float: ...
    @property
    def warnings(self) -> List[str]: ...

class Metrics:
    """Every metric of one method (spl-eval evaluate's)."""

    @property
    def label(self) -> str: ...
    @property
    def auc(self) -> float: ...
    @property
    def r_at_100p(self) -> float: ...
    @property
    def recall_at_1(self) -> float: ...
    @property
    def precision(self) -> npt.NDArray[np.float64]: ...
    @property
    def recall(self) -> npt.NDArray[np.float64]: ...
    @property
    def thresholds(self) -> npt.NDArray[np.float64]: ...
    @property
    def recall_at_n(self) -> Optional[Dict[int, float]]: ...
    @property
    def auc_vs_tolerance(
        self,
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    @property
    def queries(self) -> npt.NDArray[np.int64]: ...
    @property
    def queries_with_true_match(self) -> int: ...
    @property
    def ground_truth(self) -> str: ...
    @property
    def notes(self) -> List[str]: ...
    @property
    def relocalisation(self) -> Optional[dict]: ...
    def to_dict(self) -> dict: ...

@overload
def evaluate(
    matches: Matches,
    tolerance: Optional[int] = None,
    ground_truth: Optional[Union[PathLike, Sequence[Sequence[int]]]] = None,
    *,
    query_offset: int = 0,
    query_map: Optional[PathLike] = None,
    n_reference: Optional[int] = None,
    reference_positions: Optional[Union[ArrayLike2, PathLike]] = None,
    query_positions: Optional[Union[ArrayLike2, PathLike]] = None,
    metres: Optional[float] = None,
    lat_lon: bool = False,
    queries: Optional[Union[str, Sequence[int]]] = None,
    recall_k: Optional[Sequence[int]] = None,
    thresholds: str = "every-distinct-score",
    recall_denominator: str = "queries-with-true-match",
    jumps: Optional[Sequence[int]] = None,
    relocalised_after: int = 10,
) -> Metrics: ...
@overload
def evaluate(
    matches: Union[Mapping[str, Matches], Sequence[Matches]],
    tolerance: Optional[int] = None,
    ground_truth: Optional[Union[PathLike, Sequence[Sequence[int]]]] = None,
    *,
    query_offset: int = 0,
    query_map: Optional[PathLike] = None,
    n_reference: Optional[int] = None,
    reference_positions: Optional[Union[ArrayLike2, PathLike]] = None,
    query_positions: Optional[Union[ArrayLike2, PathLike]] = None,
    metres: Optional[float] = None,
    lat_lon: bool = False,
    queries: Optional[Union[str, Sequence[int]]] = None,
    recall_k: Optional[Sequence[int]] = None,
    thresholds: str = "every-distinct-score",
    recall_denominator: str = "queries-with-true-match",
    jumps: Optional[Sequence[int]] = None,
    relocalised_after: int = 10,
) -> Dict[str, Metrics]: ...

class Perturbed:
    descriptors: npt.NDArray[np.float32]
    positions: npt.NDArray[np.float64]
    true_positions: npt.NDArray[np.float64]
    frames: npt.NDArray[np.int64]
    jumps: List[int]
    scale: float

def perturb(
    descriptors: ArrayLike2,
    positions: ArrayLike2,
    *,
    noise: float = 0.0,
    drift: float = 0.0,
    offset: Tuple[float, float] = (0.0, 0.0),
    speed: float = 1.0,
    speed_variation: float = 0.0,
    speed_period: float = 100.0,
    pieces: int = 1,
    unit: str = "native",
    seed: int = 0,
) -> Perturbed:
    """spl-perturb on arrays: speed, then drift, noise, offset, then pieces."""
