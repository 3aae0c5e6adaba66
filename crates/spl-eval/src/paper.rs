//! The paper's own numbers (Chancán & Milford, SPL; SPEC §7 and the paper's
//! Tables III, IV, V and the St Lucia table), keyed by dataset, traversal
//! pair, method, metric and tolerance, so reports can show them beside ours.

use crate::ground_truth::Tolerance;

/// Which metric a paper value is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// AUC in percent.
    AucPercent,
    /// Maximum recall at 100 % precision, percent.
    RecallAt100PrecisionPercent,
}

/// A table of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Table {
    /// AUC at 2 / 10 / 50 frames.
    III,
    /// Gardens Point, one front-end for every method.
    IV,
    /// Maximum recall at 100 % precision.
    V,
    /// The St Lucia table.
    StLucia,
}

impl Table {
    /// Its name in the paper (`III`, `IV`, `V`, `St Lucia`).
    pub fn name(self) -> &'static str {
        match self {
            Table::III => "III",
            Table::IV => "IV",
            Table::V => "V",
            Table::StLucia => "St Lucia",
        }
    }
}

impl std::fmt::Display for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One number from the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperValue {
    pub table: Table,
    pub dataset: &'static str,
    pub reference: &'static str,
    pub query: &'static str,
    /// The paper's method name (`SPL`, `BL`, `SeqSLAM`, `DD`, `Pairwise`, …).
    pub method: &'static str,
    pub metric: Metric,
    /// `None` where the paper does not state it (Tables IV and V).
    pub tolerance: Option<Tolerance>,
    /// TW of the paper's runs (10 in Tables III and St Lucia), `None` where unstated.
    pub tw: Option<usize>,
    /// Percent.
    pub value: f64,
}

/// What a table's numbers rest on, for the footnote beside them.
pub fn table_note(table: Table) -> &'static str {
    match table {
        Table::III => "paper Table III: AUC % at tolerance 2/10/50 frames, TW 10; SeqSLAM on its SAD pixel front-end, the others on NetVLAD (Pitts30k)",
        Table::IV => "paper Table IV: AUC (shown here in %) with the same NetVLAD (Pitts30k) front-end for every method; tolerance as in MCN (Neubert et al. 2019), not stated in the paper",
        Table::V => "paper Table V: maximum recall % at 100 % precision; tolerance and TW not stated in the paper",
        Table::StLucia => "paper's St Lucia table: AUC % at 20 m, TW 10, reference 190809_0845",
    }
}

const GP: &str = "gardens_point";
const NL: &str = "nordland";
const OX: &str = "oxford_robotcar";
const SL: &str = "st_lucia";

/// Table III rows: (dataset, reference, query, method, AUC % at 2/10/50).
const TABLE_III: &[(&str, &str, &str, &str, [f64; 3])] = &[
    (GP, "day_left", "night_right", "SeqSLAM", [5.2, 12.8, 46.2]),
    (GP, "day_left", "night_right", "DD", [79.8, 93.8, 96.6]),
    (GP, "day_left", "night_right", "BL", [100.0, 100.0, 100.0]),
    (GP, "day_left", "night_right", "SPL", [100.0, 100.0, 100.0]),
    (GP, "day_right", "day_left", "SeqSLAM", [43.2, 56.5, 65.8]),
    (GP, "day_right", "day_left", "DD", [96.1, 99.5, 99.5]),
    (GP, "day_right", "day_left", "BL", [100.0, 100.0, 100.0]),
    (GP, "day_right", "day_left", "SPL", [100.0, 100.0, 100.0]),
    (NL, "summer", "fall", "SeqSLAM", [88.0, 89.0, 89.2]),
    (NL, "summer", "fall", "DD", [90.2, 93.2, 94.3]),
    (NL, "summer", "fall", "BL", [89.1, 97.8, 99.6]),
    (NL, "summer", "fall", "SPL", [82.3, 97.8, 99.8]),
    (NL, "summer", "winter", "SeqSLAM", [77.0, 77.7, 78.3]),
    (NL, "summer", "winter", "DD", [30.0, 34.6, 37.8]),
    (NL, "summer", "winter", "BL", [31.6, 70.9, 91.7]),
    (NL, "summer", "winter", "SPL", [37.8, 82.4, 97.8]),
    (OX, "overcast", "sunlight", "SeqSLAM", [9.4, 16.9, 18.6]),
    (OX, "overcast", "sunlight", "DD", [4.9, 16.1, 27.2]),
    (OX, "overcast", "sunlight", "BL", [78.4, 96.7, 100.0]),
    (OX, "overcast", "sunlight", "SPL", [66.9, 97.9, 100.0]),
    (OX, "overcast", "night", "SeqSLAM", [1.3, 3.9, 12.0]),
    (OX, "overcast", "night", "DD", [87.1, 87.1, 87.1]),
    (OX, "overcast", "night", "BL", [69.6, 93.1, 99.3]),
    (OX, "overcast", "night", "SPL", [53.2, 96.0, 99.9]),
];

/// Table IV: Gardens Point AUC (fraction) for D-L→N-R, D-R→D-L, D-R→N-R.
const TABLE_IV: &[(&str, [f64; 3])] = &[
    ("Pairwise", [0.41, 0.98, 0.52]),
    ("ABLE", [0.79, 1.0, 0.8]),
    ("ISM", [0.61, 0.69, 0.64]),
    ("OPR", [0.48, 0.69, 0.64]),
    ("VPR", [0.29, 0.69, 0.47]),
    ("HMM", [0.02, 0.33, 0.20]),
    ("SeqSLAM", [0.15, 0.68, 0.30]),
    ("MCN", [0.43, 0.99, 0.54]),
    ("DD", [0.93, 0.99, 0.98]),
    ("BL", [0.99, 0.99, 0.99]),
    ("SPL", [1.0, 1.0, 1.0]),
];
const TABLE_IV_PAIRS: [(&str, &str); 3] = [
    ("day_left", "night_right"),
    ("day_right", "day_left"),
    ("day_right", "night_right"),
];

/// Table V (Gardens Point and Nordland columns): R@100P % for
/// GP D(L)→D(R), GP D(R)→N(R), Nordland summer→winter, GP D(L)→N(R); NaN = "–".
const TABLE_V: &[(&str, [f64; 4])] = &[
    ("FAB-MAP", [2.0, f64::NAN, f64::NAN, f64::NAN]),
    ("VLAD-based", [19.5, 2.5, 2.0, f64::NAN]),
    ("SeqSLAM", [1.0, 3.0, 4.6, f64::NAN]),
    ("SMART", [13.0, 5.0, 4.4, f64::NAN]),
    ("CNN+Seq", [45.0, 48.0, 9.0, 14.0]),
    ("RISF", [46.0, 63.0, 22.9, 67.5]),
    ("BL", [99.0, 99.0, 1.2, 99.0]),
    ("SPL", [100.0, 100.0, 2.5, 100.0]),
];
const TABLE_V_PAIRS: [(&str, &str, &str); 4] = [
    (GP, "day_left", "day_right"),
    (GP, "day_right", "night_right"),
    (NL, "summer", "winter"),
    (GP, "day_left", "night_right"),
];

const ST_LUCIA_QUERIES: [&str; 8] = [
    "100909_1000",
    "100909_1210",
    "100909_1410",
    "110909_1545",
    "180809_1545",
    "190809_1410",
    "210809_1000",
    "210809_1210",
];
const ST_LUCIA: &[(&str, [f64; 8])] = &[
    (
        "SeqSLAM",
        [61.64, 50.04, 48.74, 27.39, 44.12, 61.32, 44.51, 38.19],
    ),
    (
        "DD",
        [97.89, 92.71, 78.03, 57.47, 74.58, 67.28, 98.98, 92.79],
    ),
    (
        "SPL",
        [99.94, 99.68, 99.54, 96.65, 98.99, 99.61, 99.78, 97.07],
    ),
];

/// Every number of the paper this crate knows.
pub fn all() -> Vec<PaperValue> {
    let mut v = Vec::new();
    for &(dataset, reference, query, method, vals) in TABLE_III {
        for (t, val) in [2, 10, 50].into_iter().zip(vals) {
            v.push(PaperValue {
                table: Table::III,
                dataset,
                reference,
                query,
                method,
                metric: Metric::AucPercent,
                tolerance: Some(Tolerance::Frames(t)),
                tw: Some(10),
                value: val,
            });
        }
    }
    for &(method, vals) in TABLE_IV {
        for ((reference, query), val) in TABLE_IV_PAIRS.into_iter().zip(vals) {
            v.push(PaperValue {
                table: Table::IV,
                dataset: GP,
                reference,
                query,
                method,
                metric: Metric::AucPercent,
                tolerance: None,
                tw: None,
                value: val * 100.0,
            });
        }
    }
    for &(method, vals) in TABLE_V {
        for ((dataset, reference, query), val) in TABLE_V_PAIRS.into_iter().zip(vals) {
            if !val.is_nan() {
                v.push(PaperValue {
                    table: Table::V,
                    dataset,
                    reference,
                    query,
                    method,
                    metric: Metric::RecallAt100PrecisionPercent,
                    tolerance: None,
                    tw: None,
                    value: val,
                });
            }
        }
    }
    for &(method, vals) in ST_LUCIA {
        for (query, val) in ST_LUCIA_QUERIES.into_iter().zip(vals) {
            v.push(PaperValue {
                table: Table::StLucia,
                dataset: SL,
                reference: "190809_0845",
                query,
                method,
                metric: Metric::AucPercent,
                tolerance: Some(Tolerance::Metres(20.0)),
                tw: Some(10),
                value: val,
            });
        }
    }
    v
}

fn squash(s: &str) -> String {
    s.chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '+')
        .collect::<String>()
        .to_ascii_lowercase()
}

/// The paper's name for a method label (`SPL`, `spl-tw10` → `SPL`;
/// `seqslam-cosine` → `SeqSLAM`; `delta` → `DD`; `pairwise-cosine` → `Pairwise`).
pub fn method_name(label: &str) -> Option<&'static str> {
    let known = |s: &str| -> Option<&'static str> {
        Some(match s {
            "spl" => "SPL",
            "bl" | "baseline" | "deepseqslam" => "BL",
            "seqslam" | "openseqslam" => "SeqSLAM",
            "dd" | "delta" | "deltad" | "deltadescriptors" => "DD",
            "pairwise" | "pairwisecosine" | "pairwisel2" | "netvlad" => "Pairwise",
            "able" => "ABLE",
            "ism" => "ISM",
            "opr" => "OPR",
            "vpr" => "VPR",
            "hmm" => "HMM",
            "mcn" => "MCN",
            "fabmap" => "FAB-MAP",
            "vladbased" | "vlad" => "VLAD-based",
            "smart" => "SMART",
            "cnn+seq" | "cnnseq" => "CNN+Seq",
            "risf" => "RISF",
            _ => return None,
        })
    };
    known(&squash(label)).or_else(|| {
        let first = label
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '+'))
            .find(|s| !s.is_empty())?;
        known(&squash(first))
    })
}

/// The canonical dataset key (`gardens_point`, `nordland`, `oxford_robotcar`, `st_lucia`).
pub fn dataset_key(name: &str) -> Option<&'static str> {
    Some(match squash(name).as_str() {
        "gardenspoint" | "gardenspointwalking" | "gp" => GP,
        "nordland" | "nordlandsbanen" | "nordland64x32" => NL,
        "oxford" | "oxfordrobotcar" | "robotcar" => OX,
        "stlucia" => SL,
        _ => return None,
    })
}

/// The canonical traversal name (`day_left`, `D-L`, `dl` → `day_left`; seasons as they are).
pub fn traversal_key(name: &str) -> String {
    match squash(name).as_str() {
        "dayleft" | "dl" => "day_left".into(),
        "dayright" | "dr" => "day_right".into(),
        "nightright" | "nr" => "night_right".into(),
        other => {
            let s = name.trim().to_ascii_lowercase();
            if s.chars().all(|c| c.is_ascii_digit() || c == '_') {
                s
            } else {
                other.to_string()
            }
        }
    }
}

/// The paper's value for this experiment, method, metric and tolerance, if the
/// experiment matches one the paper reports. Tables whose tolerance the
/// paper does not state match any tolerance (their footnote says so);
/// Table III and St Lucia also require TW 10 when a TW is given.
pub fn lookup(
    table: Table,
    dataset: &str,
    reference: &str,
    query: &str,
    label: &str,
    metric: Metric,
    tolerance: Tolerance,
    tw: Option<usize>,
) -> Option<PaperValue> {
    let ds = dataset_key(dataset)?;
    let (r, q) = (traversal_key(reference), traversal_key(query));
    let method = method_name(label)?;
    all().into_iter().find(|v| {
        v.table == table
            && v.dataset == ds
            && v.reference == r
            && v.query == q
            && v.method == method
            && v.metric == metric
            && v.tolerance.is_none_or(|t| t == tolerance)
            && match (v.tw, tw) {
                (Some(a), Some(b)) => a == b,
                _ => true,
            }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_table_iii_values_by_alias() {
        let v = lookup(
            Table::III,
            "Gardens Point",
            "D-L",
            "night_right",
            "SeqSLAM-cosine",
            Metric::AucPercent,
            Tolerance::Frames(10),
            Some(10),
        )
        .unwrap();
        assert_eq!(v.value, 12.8);
        let v = lookup(
            Table::III,
            "nordland",
            "summer",
            "winter",
            "spl",
            Metric::AucPercent,
            Tolerance::Frames(50),
            None,
        )
        .unwrap();
        assert_eq!(v.value, 97.8);
    }

    #[test]
    fn no_value_for_other_tolerance_or_tw() {
        let f = |t, tw| {
            lookup(
                Table::III,
                "gardens_point",
                "day_left",
                "night_right",
                "SPL",
                Metric::AucPercent,
                t,
                tw,
            )
        };
        assert!(f(Tolerance::Frames(3), Some(10)).is_none());
        assert!(f(Tolerance::Frames(2), Some(5)).is_none());
        assert!(f(Tolerance::Frames(2), Some(10)).is_some());
    }

    #[test]
    fn table_iv_and_v_values() {
        let iv = lookup(
            Table::IV,
            "gp",
            "day_right",
            "night_right",
            "pairwise-cosine",
            Metric::AucPercent,
            Tolerance::Frames(2),
            None,
        )
        .unwrap();
        assert!((iv.value - 52.0).abs() < 1e-9);
        let v = lookup(
            Table::V,
            "nordland",
            "summer",
            "winter",
            "SPL",
            Metric::RecallAt100PrecisionPercent,
            Tolerance::Frames(2),
            None,
        )
        .unwrap();
        assert_eq!(v.value, 2.5);
        assert!(
            lookup(
                Table::V,
                "gp",
                "day_left",
                "night_right",
                "SeqSLAM",
                Metric::RecallAt100PrecisionPercent,
                Tolerance::Frames(2),
                None
            )
            .is_none(),
            "the paper has '–' there"
        );
    }

    #[test]
    fn st_lucia_at_twenty_metres() {
        let v = lookup(
            Table::StLucia,
            "St Lucia",
            "190809_0845",
            "110909_1545",
            "DD",
            Metric::AucPercent,
            Tolerance::Metres(20.0),
            Some(10),
        )
        .unwrap();
        assert_eq!(v.value, 57.47);
    }

    #[test]
    fn method_aliases() {
        assert_eq!(method_name("Delta Descriptors"), Some("DD"));
        assert_eq!(method_name("BL"), Some("BL"));
        assert_eq!(method_name("SPL (TW 10)"), Some("SPL"));
        assert_eq!(method_name("something-else"), None);
    }
}
