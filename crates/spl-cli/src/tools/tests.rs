//! Tests of the tools' options.

use super::*;
use crate::stage::Output;

fn strings(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

#[test]
fn a_schedule_writes_its_options_and_the_weight_only_where_positions_are_read() {
    let schedule = Schedule {
        batch: Some(64),
        batch_block: Some(8),
        lr: Some(0.003),
        position_weight: Some(5.0),
        stop_at_top1: Some(0.99),
    };
    let tail = |inputs| {
        let mut t = TrainArgs::model(Arch::Spl, inputs, 10, 30);
        t.schedule = schedule;
        t.to_args()[8..].to_vec()
    };
    let words = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
    let common = "--seed 0 --batch-size 64 --batch-block 8 --lr 0.003";
    assert_eq!(
        tail(LearnedInputs::Both),
        words(&format!("{common} --position-weight 5 --stop-at-top1 0.99"))
    );
    assert_eq!(
        tail(LearnedInputs::Descriptors),
        words(&format!("{common} --stop-at-top1 0.99"))
    );
    assert_eq!(
        schedule.describe("30 epochs"),
        "up to 30 epochs, stopping once training top-1 reaches 0.99, mini-batches of 64 windows \
         (shuffled in runs of 8 consecutive), Adam lr 3e-3"
    );
    let single = Schedule {
        batch_block: Some(1),
        ..schedule
    };
    let mut t = TrainArgs::model(Arch::Spl, LearnedInputs::Both, 10, 30);
    t.schedule = single;
    assert!(!t.to_args().contains(&"--batch-block".to_string()));
    assert!(single
        .describe("1 epoch")
        .ends_with("mini-batches of 64 windows, Adam lr 3e-3"));
    assert_eq!(
        Schedule::PAPER.describe("50 epochs"),
        "50 epochs, full batch (all windows), Adam lr 1e-3"
    );
    assert_eq!(Schedule::PAPER.weight(), "× 500");
    assert!(schedule.differs_from_paper());
    assert!(!Schedule::PAPER.differs_from_paper());
    let paper_values = Schedule {
        lr: Some(1e-3),
        position_weight: Some(500.0),
        stop_at_top1: Some(0.99),
        ..Schedule::PAPER
    };
    assert!(!paper_values.differs_from_paper());
}

#[test]
fn train_options_leave_out_what_is_unset() {
    let mut t = TrainArgs::model(Arch::DeepSeqSlam, LearnedInputs::Both, 10, 200);
    t.schedule.batch = Some(64);
    assert_eq!(
        t.to_args(),
        strings(&[
            "--arch",
            "deepseqslam",
            "--inputs",
            "both",
            "--tw",
            "10",
            "--epochs",
            "200",
            "--seed",
            "0",
            "--batch-size",
            "64"
        ])
    );
    let robust = TrainArgs {
        arch: None,
        inputs: None,
        augment: vec![Augment::Speed { min: 0.5, max: 2.0 }],
        ..TrainArgs::model(Arch::Spl, LearnedInputs::Both, 4, 3)
    };
    assert_eq!(
        robust.to_args(),
        strings(&[
            "--tw",
            "4",
            "--epochs",
            "3",
            "--seed",
            "0",
            "--augment-speed",
            "0.5,2"
        ])
    );
}

#[test]
fn match_options_name_the_method_and_its_settings() {
    let s = MatchArgs::SeqSlam {
        difference: None,
        resize: Some((64, 32)),
        ds: Some(10),
    };
    assert_eq!(s.method().as_arg(), "seqslam");
    assert_eq!(s.to_args(), strings(&["--resize", "64x32", "--ds", "10"]));
    let h = MatchArgs::Hmm {
        difference: Some(Distance::Cosine),
        length: 5,
    };
    assert_eq!(
        h.to_args(),
        strings(&["--difference", "cosine", "--length", "5"])
    );
    assert!(MatchArgs::Opr.to_args().is_empty());
    assert!(MatchArgs::Ism.to_args().is_empty());
    assert_eq!(MatchArgs::Ism.method().as_arg(), "ism");
    assert!(MatchArgs::Mcn.to_args().is_empty());
    assert_eq!(MatchArgs::Mcn.method().as_arg(), "mcn");
    assert!(MatchArgs::Vpr.to_args().is_empty());
    assert_eq!(MatchArgs::Vpr.method().as_arg(), "vpr");
}

#[test]
fn eval_options_put_ground_truth_first_and_figures_last() {
    let e = EvalArgs {
        ground_truth: GroundTruth::by_position(20.0, "r.csv".into(), "q.csv".into()),
        dataset: "st_lucia".into(),
        reference: "a".into(),
        query: "b".into(),
        tw: 10,
        weights: "w".into(),
        images: Some(("ri".into(), "qi".into())),
        query_map: Some(Output::outside("m.csv".into(), "k")),
        note: Some("n".into()),
        jumps: None,
    };
    let a = e.to_args();
    assert_eq!(
        a[..6],
        strings(&[
            "--ref-positions",
            "r.csv",
            "--query-positions",
            "q.csv",
            "--metres",
            "20"
        ])
    );
    assert_eq!(
        a[a.len() - 8..],
        strings(&[
            "--reference-images",
            "ri",
            "--query-images",
            "qi",
            "--query-map",
            "m.csv",
            "--note",
            "n"
        ])
    );
    // A cut query's jumps go last, named in the key by their stage's key.
    let cut = EvalArgs {
        jumps: Some(Output::outside(
            "p/perturbation.json".into(),
            "pk/perturbation.json",
        )),
        ..e.clone()
    };
    assert!(cut
        .to_args()
        .ends_with(&strings(&["--jumps", "p/perturbation.json"])));
    let key = cut.key_args();
    assert!(
        key.ends_with(&strings(&["--jumps", "pk/perturbation.json"])),
        "{key:?}"
    );
    assert!(!key.iter().any(|a| a == "m.csv"), "{key:?}");
    assert_eq!(e.ground_truth.describe(), "within 20 m (positions)");
    assert_eq!(GroundTruth::frames(2).describe(), "±2 frames");
}
