//! `spl-extract --model NET.pt`: a TorchScript network as the front-end, on
//! the committed fixtures of scripts/make_torchscript_fixtures.py
//! (tests/fixtures/torchscript/: a tiny conv + pooling + linear to 16-d, and
//! two models wrong on purpose).

use spl_encoder::preprocess::{load_batch, Normalise};
use spl_encoder::{Resize, TorchScript};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tch::{Device, Tensor};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/torchscript")
        .join(name)
}

fn extract(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spl-extract"))
        .args(["--quiet", "--device", "cpu"])
        .args(args)
        .env_remove("SPL_WEIGHTS")
        .output()
        .unwrap()
}

/// `spl-extract --model MODEL --images IMGS --out OUT EXTRA…`, in fp32
/// unless `extra` names a precision.
fn with_model(model: &Path, imgs: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "--model",
        model.to_str().unwrap(),
        "--images",
        imgs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    if !extra.contains(&"--precision") {
        args.extend(["--precision", "fp32"]);
    }
    args.extend_from_slice(extra);
    extract(&args)
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "spl-extract failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn failed(out: Output) -> String {
    assert!(!out.status.success(), "spl-extract did not fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn sidecar(npy: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(npy.with_extension("json")).unwrap()).unwrap()
}

/// Five small colour images of two sizes in `dir/imgs`, in name order.
fn images(dir: &Path) -> (PathBuf, Vec<PathBuf>) {
    let imgs = dir.join("imgs");
    std::fs::create_dir_all(&imgs).unwrap();
    let paths: Vec<PathBuf> = (0..5u32)
        .map(|k| {
            let p = imgs.join(format!("s{k}.png"));
            image::RgbImage::from_fn(40 + 8 * (k % 2), 30, |x, y| {
                image::Rgb([
                    (x * 6 + k * 50) as u8,
                    (y * 8 + k * 7) as u8,
                    ((x + y) * 3 * (k + 1)) as u8,
                ])
            })
            .save(&p)
            .unwrap();
            p
        })
        .collect();
    (imgs, paths)
}

fn to_tensor(a: &ndarray::Array2<f32>) -> Tensor {
    Tensor::from_slice(a.as_slice().unwrap()).view([a.nrows() as i64, a.ncols() as i64])
}

/// The largest `1 − cos` between corresponding rows.
fn worst_one_minus_cos(a: &Tensor, b: &Tensor) -> f64 {
    let cos = (a * b).sum_dim_intlist([1].as_slice(), false, tch::Kind::Double)
        / (a.norm_scalaropt_dim(2, [1].as_slice(), false)
            * b.norm_scalaropt_dim(2, [1].as_slice(), false))
        .to_kind(tch::Kind::Double);
    let one_minus: Tensor = 1.0 - cos;
    one_minus.max().double_value(&[])
}

fn tiny(l2: bool) -> TorchScript {
    TorchScript::load(&fixture("tiny.pt"), Device::Cpu, Normalise::ImagenetRgb, l2).unwrap()
}

#[test]
fn libtorch_runs_the_fixture_as_pytorch_did() {
    let x = spl_core::npy::read_f32(&fixture("tiny_input.npy")).unwrap();
    let shape: Vec<i64> = x.shape().iter().map(|&d| d as i64).collect();
    let x = Tensor::from_slice(x.as_slice().unwrap()).view(shape.as_slice());
    let want = to_tensor(&spl_core::npy::read_f32_2d(&fixture("tiny_output.npy")).unwrap());
    let got = tiny(false).forward(&x).unwrap();
    assert_eq!(got.size(), vec![2, 16]);
    let diff = (&got - &want).abs().max().double_value(&[]);
    assert!(diff < 1e-5, "max |libtorch − PyTorch| = {diff}");
    assert!(worst_one_minus_cos(&got, &want) <= 1e-6);
}

#[test]
fn extract_with_a_model_gives_its_outputs_and_records_it() {
    let dir = tempfile::tempdir().unwrap();
    let (imgs, paths) = images(dir.path());
    let out = dir.path().join("d.npy");
    let model = fixture("tiny.pt");
    ok(with_model(
        &model,
        &imgs,
        &out,
        &["--size", "32", "--batch-size", "2"],
    ));
    let got = spl_core::npy::read_f32_2d(&out).unwrap();
    assert_eq!(got.dim(), (5, 16));
    // The same preprocessing by the library, the module fed directly.
    let resize = Resize::Exact {
        width: 32,
        height: 32,
    };
    let x = load_batch(&paths, resize, &spl_encoder::InputNorm::ImagenetRgb, None).unwrap();
    let want = tiny(false).forward(&x).unwrap();
    let worst = worst_one_minus_cos(&to_tensor(&got), &want);
    assert!(worst <= 1e-6, "1 − cos = {worst}");
    let s = sidecar(&out);
    let sha = spl_core::sha256_file(&model).unwrap();
    assert_eq!(s["weights"]["sha256"], sha.as_str());
    let id = format!("torchscript:tiny.pt@{}", &sha[..12]);
    assert_eq!(s["weights"]["id"], id.as_str());
    assert_eq!(s["weights"]["kind"], "torchscript");
    assert_eq!(s["dim"], 16);
    assert_eq!(s["preprocessing"]["input"]["kind"], "imagenet-rgb");
    let resolved = &s["record"]["settings"]["resolved"];
    assert_eq!(resolved["model_sha256"], sha.as_str());
    assert_eq!(resolved["weights_id"], id.as_str());
}

#[test]
fn l2_normalise_and_normalise_options_are_applied() {
    let dir = tempfile::tempdir().unwrap();
    let (imgs, paths) = images(dir.path());
    let model = fixture("tiny.pt");
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        ok(with_model(
            &model,
            &imgs,
            &out,
            &[&["--size", "24"], extra].concat(),
        ));
        out
    };
    let unit = spl_core::npy::read_f32_2d(&run("u.npy", &["--l2-normalise"])).unwrap();
    for r in unit.rows() {
        let n = r.dot(&r).sqrt();
        assert!((n - 1.0).abs() < 1e-5, "row norm {n}");
    }
    let out = run("n.npy", &["--normalise", "0.5,0.25"]);
    let got = to_tensor(&spl_core::npy::read_f32_2d(&out).unwrap());
    assert_eq!(
        sidecar(&out)["preprocessing"]["input"],
        serde_json::json!({"kind": "rgb", "mean": [0.5, 0.5, 0.5], "std": [0.25, 0.25, 0.25]})
    );
    let mut planes = Vec::new();
    let norm: Normalise = "0.5,0.25".parse().unwrap();
    for p in &paths {
        let img = spl_encoder::preprocess::load_rgb(p).unwrap();
        let resize = Resize::Exact {
            width: 24,
            height: 24,
        };
        planes.extend(spl_encoder::preprocess::to_chw_with(&img, resize, &norm).0);
    }
    let x = Tensor::from_slice(&planes).view([5, 3, 24, 24]);
    let want = TorchScript::load(&model, Device::Cpu, norm, false)
        .unwrap()
        .forward(&x)
        .unwrap();
    assert!(worst_one_minus_cos(&got, &want) <= 1e-6);
}

#[test]
fn an_interrupted_model_run_resumes_and_another_model_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (imgs, _) = images(dir.path());
    let run = |(model, out, extra): (&Path, &Path, &[&str])| {
        with_model(
            model,
            &imgs,
            out,
            &[&["--size", "16", "--batch-size", "2"], extra].concat(),
        )
    };
    let tiny = fixture("tiny.pt");
    let fresh = dir.path().join("fresh.npy");
    ok(run((&tiny, &fresh, &[])));
    // Batches [s0, s1], [s2, s3], [s4]: a corrupt s4 stops the run after two.
    let out = dir.path().join("d.npy");
    let bad = imgs.join("s4.png");
    let keep = std::fs::read(&bad).unwrap();
    std::fs::write(&bad, b"not a png").unwrap();
    let e = failed(run((&tiny, &out, &[])));
    assert!(e.contains("s4.png"), "{e}");
    let pdir = spl_encoder::extract::partial_dir(&out);
    assert!(pdir.join("batch-000001.npy").is_file() && !out.exists());
    std::fs::write(&bad, keep).unwrap();
    // Another model, or another normalisation, is refused on that partial run.
    let grey = fixture("wrong_grey.pt");
    let other: [(&Path, &Path, &[&str]); 3] = [
        (&grey, &out, &[]),
        (&tiny, &out, &["--normalise", "none"]),
        (&tiny, &out, &["--l2-normalise"]),
    ];
    for a in other {
        let e = failed(run(a));
        assert!(e.contains("partial run"), "{e}");
    }
    // The same model resumes the two finished batches.
    ok(run((&tiny, &out, &[])));
    let s = sidecar(&out);
    assert_eq!(s["timings"]["resumed_batches"], 2);
    assert_eq!(s["timings"]["images_this_run"], 1);
    assert_eq!(
        spl_core::npy::read_f32_2d(&out).unwrap(),
        spl_core::npy::read_f32_2d(&fresh).unwrap()
    );
}

#[test]
fn a_wrong_model_is_an_error_naming_the_file_and_what_was_fed() {
    let dir = tempfile::tempdir().unwrap();
    let (imgs, _) = images(dir.path());
    let out = dir.path().join("d.npy");
    let run = |model: &Path| {
        failed(with_model(
            model,
            &imgs,
            &out,
            &["--size", "16", "--batch-size", "4", "--force"],
        ))
    };
    let e = run(&fixture("wrong_4d.pt"));
    assert!(e.contains("wrong_4d.pt"), "{e}");
    assert!(e.contains("[4, 8, 16, 16]"), "{e}");
    assert!(e.contains("[4, D]"), "{e}");
    let e = run(&fixture("wrong_grey.pt"));
    assert!(e.contains("wrong_grey.pt"), "{e}");
    assert!(e.contains("refused its input"), "{e}");
    assert!(e.contains("[4, 3, 16, 16] float32"), "{e}");
    let not_a_model = dir.path().join("junk.pt");
    std::fs::write(&not_a_model, b"not a model").unwrap();
    let e = run(&not_a_model);
    assert!(e.contains("junk.pt") && e.contains("TorchScript"), "{e}");
    assert!(!out.exists());
}

#[test]
fn weights_and_model_are_exclusive_and_one_is_needed() {
    let dir = tempfile::tempdir().unwrap();
    let (imgs, _) = images(dir.path());
    let out = dir.path().join("d.npy");
    let common = [
        "--images",
        imgs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let model = fixture("tiny.pt");
    let e = failed(extract(
        &[
            &common[..],
            &["--model", model.to_str().unwrap(), "--weights", "w.json"],
        ]
        .concat(),
    ));
    assert!(e.contains("exclusive"), "{e}");
    let e = failed(extract(&common));
    assert!(e.contains("--weights") && e.contains("--model"), "{e}");
    // --normalise and --l2-normalise belong to --model.
    let e = failed(extract(
        &[&common[..], &["--weights", "w.json", "--l2-normalise"]].concat(),
    ));
    assert!(e.contains("--model"), "{e}");
    // SPL_WEIGHTS from the environment gives way to --model.
    let s = Command::new(env!("CARGO_BIN_EXE_spl-extract"))
        .args(["--quiet", "--device", "cpu", "--size", "16"])
        .args(common)
        .args(["--model", model.to_str().unwrap()])
        .env("SPL_WEIGHTS", dir.path().join("absent.json"))
        .output()
        .unwrap();
    ok(s);
    assert_eq!(spl_core::npy::read_f32_2d(&out).unwrap().ncols(), 16);
}

#[test]
fn bf16_runs_the_model_in_bfloat16_close_to_fp32() {
    let dir = tempfile::tempdir().unwrap();
    let (imgs, _) = images(dir.path());
    let model = fixture("tiny.pt");
    let run = |name: &str, precision: &str| {
        let out = dir.path().join(name);
        ok(with_model(
            &model,
            &imgs,
            &out,
            &["--size", "16", "--precision", precision],
        ));
        assert_eq!(sidecar(&out)["precision"], precision);
        to_tensor(&spl_core::npy::read_f32_2d(&out).unwrap())
    };
    let (fp32, bf16) = (run("f.npy", "fp32"), run("b.npy", "bf16"));
    let worst = worst_one_minus_cos(&fp32, &bf16);
    assert!(worst < 1e-3, "bf16 1 − cos = {worst}");
}

/// Our VGG16-NetVLAD with the offline default weights, exported by
/// `scripts/make_torchscript_fixtures.py --vgg` beside its manifest (not
/// committed: 59 MB; skipped when absent), gives the native encoder's rows.
#[test]
fn our_network_exported_as_torchscript_gives_the_native_descriptors() {
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/built");
    let name = "offline-imagenet-vgg16-netvlad8-gp-dayright";
    let (manifest, model) = (
        built.join(format!("{name}.json")),
        built.join(format!("{name}.pt")),
    );
    if !manifest.is_file() || !model.is_file() {
        eprintln!(
            "skipped: {} or {} missing (make weights; then scripts/make_torchscript_fixtures.py \
             --vgg {})",
            manifest.display(),
            model.display(),
            manifest.display()
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (imgs, _) = images(dir.path());
    let size = ["--size", "96", "--batch-size", "3", "--precision", "fp32"];
    let ts = dir.path().join("ts.npy");
    ok(with_model(&model, &imgs, &ts, &size));
    let native = dir.path().join("native.npy");
    ok(extract(
        &[
            &[
                "--weights",
                manifest.to_str().unwrap(),
                "--images",
                imgs.to_str().unwrap(),
                "--out",
                native.to_str().unwrap(),
            ],
            &size[..],
        ]
        .concat(),
    ));
    let a = to_tensor(&spl_core::npy::read_f32_2d(&ts).unwrap());
    let b = to_tensor(&spl_core::npy::read_f32_2d(&native).unwrap());
    assert_eq!(a.size(), vec![5, 4096]);
    let worst = worst_one_minus_cos(&a, &b);
    eprintln!("TorchScript export vs native: worst 1 − cos = {worst:e}");
    assert!(worst <= 1e-6, "1 − cos = {worst}");
}
