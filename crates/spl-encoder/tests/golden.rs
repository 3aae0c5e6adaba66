//! Golden tests against PyTorch: the fixtures in `tests/fixtures/` were made
//! by `make_golden.py` (a tiny VGG-like trunk + NetVLAD + float64 WPCA with
//! fixed random weights, saved with `torch.save` in the zip and the legacy
//! format). Each checkpoint goes through the real converter
//! (`scripts/convert_torch_checkpoint.py`, standard library + numpy only) and
//! the Rust encoder must reproduce PyTorch's outputs to within float32
//! rounding ([`tolerance`]), on whatever x86-64 CPU the tests run.

use spl_encoder::weights;
use spl_encoder::EncoderConfig;
use std::path::{Path, PathBuf};
use std::process::Command;
use tch::{Device, Tensor};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn python() -> PathBuf {
    std::env::var_os("SPL_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"))
}

fn npy(name: &str) -> Tensor {
    let a = spl_core::npy::read_f32(&fixtures().join(name)).unwrap();
    let shape: Vec<i64> = a.shape().iter().map(|&s| s as i64).collect();
    Tensor::from_slice(a.as_slice().unwrap()).view(shape.as_slice())
}

/// `max |a − b| / max |b|`: the error relative to the reference's largest
/// value, so one bound serves conv features (up to ~70 here) and unit-norm
/// descriptors alike.
fn rel_err(a: &Tensor, b: &Tensor) -> f64 {
    assert_eq!(a.size(), b.size());
    let scale = b.abs().max().double_value(&[]);
    assert!(scale > 0.0, "reference is all zeros");
    (a - b).abs().max().double_value(&[]) / scale
}

/// The bound on [`rel_err`] for a value computed through `depth` float32
/// multiply-adds in a row (the sum of the fan-ins along the way).
///
/// The fixtures were made by PyTorch on one CPU; here libtorch may pick other
/// kernels (oneDNN or MKL code paths for AVX2, AVX-512 or AMX, other blocking
/// and summation order), so results agree only to rounding: each float32
/// operation is exact to ε = 2^-23 ≈ 1.2e-7 relative, and a sum of n terms in
/// another order can differ by up to about n·ε of its largest term. So the
/// bound is ε × depth, with a factor of 4 for the products and
/// normalisations between the sums. Measured: 2.8e-7 on the conv features of
/// an AVX2 AMD EPYC (1.9e-5 absolute on values up to 67, which failed the old
/// 1e-5 absolute bound), against bounds of 6e-5 and more; a wrong layout or a
/// transposed kernel errs by O(1) (`a_transposed_kernel_is_caught`).
fn tolerance(depth: usize) -> f64 {
    4.0 * f64::from(f32::EPSILON) * depth as f64
}

/// Accumulation depths of the tiny fixture network (trunk [[5, 6], [8]],
/// K = 4, D = 8, WPCA to 6, input 3×20×24): the three 3×3 convolutions sum
/// 27, 45 and 54 products; NetVLAD adds a D-term norm, a D-term assignment,
/// a sum over the 10×12 locations and two norms (D and K·D terms); WPCA a
/// K·D-term product and a 6-term norm.
const DEPTH_FEATURES: usize = 27 + 45 + 54;
const DEPTH_VLAD: usize = DEPTH_FEATURES + 8 + 8 + 120 + 8 + 32;
const DEPTH_OUTPUT: usize = DEPTH_VLAD + 32 + 6;

fn convert(ckpt: &str, out: &Path) {
    let py = python();
    assert!(
        py.exists(),
        "{} not found: run `make venv` (or set SPL_PYTHON to a Python with numpy and safetensors)",
        py.display()
    );
    let st = Command::new(&py)
        .arg(repo_root().join("scripts/convert_torch_checkpoint.py"))
        .arg(fixtures().join(ckpt))
        .arg(out)
        .args(["--id", "tiny-golden"])
        .status()
        .unwrap();
    assert!(st.success(), "converter failed on {ckpt}");
}

fn load_converted(ckpt: &str, dir: &Path) -> weights::Loaded {
    let out = dir.join("tiny");
    convert(ckpt, &out);
    let l = weights::load(&out.with_extension("json"), Device::Cpu).unwrap();
    assert_eq!(l.manifest.architecture.trunk, vec![vec![5, 6], vec![8]]);
    assert_eq!(l.manifest.architecture.whiten_dim, Some(6));
    l
}

/// Relative errors of the three stages against PyTorch's.
fn stage_errors(l: &weights::Loaded) -> [f64; 3] {
    let x = npy("tiny_input.npy");
    tch::no_grad(|| {
        let f = l.encoder.features(&x);
        let v = l.encoder.vlad(&f);
        let y = l.encoder.whiten(&v);
        // The output is really unit-norm (values ~1: an absolute bound is a
        // relative one; 6 terms).
        let norms = y.norm_scalaropt_dim(2, [1].as_slice(), false);
        let ones = Tensor::ones([3], (tch::Kind::Float, Device::Cpu));
        let en = rel_err(&norms, &ones);
        assert!(en <= tolerance(6), "output norms differ from 1 by {en}");
        [
            rel_err(&f, &npy("tiny_features.npy")),
            rel_err(&v, &npy("tiny_vlad.npy")),
            rel_err(&y, &npy("tiny_output.npy")),
        ]
    })
}

fn check_against_pytorch(ckpt: &str) {
    let dir = tempfile::tempdir().unwrap();
    let l = load_converted(ckpt, dir.path());
    let [ef, ev, ey] = stage_errors(&l);
    eprintln!("{ckpt}: relative errors features {ef:.2e}, NetVLAD {ev:.2e}, output {ey:.2e}");
    let (tf, tv, ty) = (
        tolerance(DEPTH_FEATURES),
        tolerance(DEPTH_VLAD),
        tolerance(DEPTH_OUTPUT),
    );
    assert!(
        ef <= tf,
        "{ckpt}: conv features differ by {ef:.2e} of their largest value (bound {tf:.2e})"
    );
    assert!(
        ev <= tv,
        "{ckpt}: NetVLAD differs by {ev:.2e} of its largest value (bound {tv:.2e})"
    );
    assert!(
        ey <= ty,
        "{ckpt}: whitened output differs by {ey:.2e} of its largest value (bound {ty:.2e})"
    );
}

/// The tolerance is loose enough for other CPUs' kernels but not for a real
/// bug: a conv kernel read transposed (HW swapped, as a mixed-up HWIO/OIHW
/// conversion would) or the WPCA matrix with its rows shuffled fails it.
#[test]
fn a_transposed_kernel_is_caught() {
    let dir = tempfile::tempdir().unwrap();
    let l = load_converted("tiny_netvlad_zip.pth.tar", dir.path());
    let vars = l.store.variables();
    tch::no_grad(|| {
        let mut w = vars["encoder.2.weight"].shallow_clone();
        let t = w.transpose(2, 3).contiguous();
        w.copy_(&t);
    });
    let [ef, ev, ey] = stage_errors(&l);
    eprintln!("transposed conv kernel: relative errors {ef:.2e} {ev:.2e} {ey:.2e}");
    assert!(ef > 10.0 * tolerance(DEPTH_FEATURES), "features {ef}");
    assert!(ev > 10.0 * tolerance(DEPTH_VLAD), "NetVLAD {ev}");
    assert!(ey > 10.0 * tolerance(DEPTH_OUTPUT), "output {ey}");

    let l = load_converted("tiny_netvlad_zip.pth.tar", dir.path());
    let vars = l.store.variables();
    tch::no_grad(|| {
        let mut w = vars["WPCA.0.weight"].shallow_clone();
        let t = w.roll([1].as_slice(), [0].as_slice());
        w.copy_(&t);
    });
    let [ef, _, ey] = stage_errors(&l);
    assert!(ef <= tolerance(DEPTH_FEATURES), "features {ef}");
    assert!(
        ey > 10.0 * tolerance(DEPTH_OUTPUT),
        "output with shuffled WPCA {ey}"
    );
}

#[test]
fn zip_checkpoint_matches_pytorch() {
    check_against_pytorch("tiny_netvlad_zip.pth.tar");
}

#[test]
fn legacy_checkpoint_matches_pytorch() {
    check_against_pytorch("tiny_netvlad_legacy.pth.tar");
}

#[test]
fn patch_netvlad_full_key_layout_matches() {
    let text = std::fs::read_to_string(fixtures().join("patchnetvlad_wpca4096_keys.json")).unwrap();
    let layout: serde_json::Value = serde_json::from_str(&text).unwrap();
    let layout = layout.as_object().unwrap();
    let ours = EncoderConfig::vgg16(64, Some(4096)).expected_keys();
    assert_eq!(ours.len(), layout.len(), "key count");
    for (k, shape) in ours {
        let entry = layout
            .get(&k)
            .unwrap_or_else(|| panic!("PyTorch layout lacks {k}"));
        let theirs: Vec<i64> = entry["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_i64().unwrap())
            .collect();
        assert_eq!(theirs, shape, "{k}");
    }
    assert_eq!(layout["WPCA.0.weight"]["dtype"], "float64");
}

/// The offline default trunk's converter (`scripts/convert_onnx_vgg16.py`)
/// refuses what is not the measured file: its self-test builds small
/// synthetic ONNX graphs and wheels (no download) and checks that a folded
/// and an unfolded export convert exactly, and that 12 convolutions, a
/// stride of 2, random (non-ImageNet) kernels and wrong sha256s are refused.
#[test]
fn onnx_trunk_converter_self_test_passes() {
    let py = python();
    assert!(
        py.exists(),
        "{} not found: run `make venv` (or set SPL_PYTHON to a Python with numpy, onnx and safetensors)",
        py.display()
    );
    let o = Command::new(&py)
        .arg(repo_root().join("scripts/convert_onnx_vgg16.py"))
        .arg("--self-test")
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "self-test failed:\n{text}");
    assert!(text.contains("self-test passed"), "{text}");
}
