//! Tests of the pickle reader: hand-written pickles, numpy's own files
//! (tests/fixtures/vpr_bench) and malformed or hostile input.

use super::machine::{long_le, Value};
use super::plain::{decode, nest};
use super::*;

/// A protocol-2 pickle written by hand: `[0, [1, 2]]` as a list.
#[test]
fn hand_written_list_pickle() {
    let p = b"\x80\x02]q\x00(K\x00]q\x01(K\x01K\x02ee.";
    let (arena, root) = Machine::new(p).run().unwrap();
    let v = Reader::new(&arena, p.len()).plain(root, 0).unwrap();
    assert_eq!(
        v,
        Plain::Seq(vec![
            Plain::Int(0),
            Plain::Seq(vec![Plain::Int(1), Plain::Int(2)])
        ])
    );
}

#[test]
fn memoised_list_is_seen_with_later_items() {
    // l = []; memo; then [l, l] after appending 7 to l.
    let p = b"\x80\x02]q\x00K\x07ah\x00\x86.";
    let (arena, root) = Machine::new(p).run().unwrap();
    let v = Reader::new(&arena, p.len()).plain(root, 0).unwrap();
    let l = Plain::Seq(vec![Plain::Int(7)]);
    assert_eq!(v, Plain::Seq(vec![l.clone(), l]));
}

#[test]
fn long_and_negative_integers() {
    assert_eq!(long_le(&[0xff]).unwrap(), -1);
    assert_eq!(long_le(&[0x00, 0x01]).unwrap(), 256);
    assert_eq!(long_le(&[0x00, 0x80]).unwrap(), -32768);
    let d = decode("<i2", &[0xfe, 0xff, 0x05, 0x00]).unwrap();
    assert_eq!(d, vec![Plain::Int(-2), Plain::Int(5)]);
    let d = decode(">i4", &[0, 0, 1, 0]).unwrap();
    assert_eq!(d, vec![Plain::Int(256)]);
}

#[test]
fn fortran_order_nesting() {
    let flat: Vec<Plain> = (0..6).map(Plain::Int).collect();
    // Fortran [2 × 3]: element (i, j) at j*2 + i.
    let Plain::Seq(rows) = nest(flat, &[2, 3], true) else {
        panic!()
    };
    assert_eq!(
        rows[1],
        Plain::Seq(vec![Plain::Int(1), Plain::Int(3), Plain::Int(5)])
    );
}

fn fixtures() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/vpr_bench")
}

/// Every fixture that scripts/make_vpr_bench_fixtures.py wrote reads as
/// numpy's own loader read it (expected.json).
#[test]
fn vpr_bench_files_read_as_numpy_reads_them() {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).unwrap();
    let expected: serde_json::Value = serde_json::from_str(&text).unwrap();
    let files = expected["files"].as_object().unwrap();
    assert_eq!(files.len(), 6);
    for (name, want) in files {
        let want: Vec<Vec<usize>> = serde_json::from_value(want.clone()).unwrap();
        let got = read_vpr_bench(&fixtures().join(name), None).unwrap();
        assert_eq!(got, want, "{name}");
    }
}

/// numpy 1 (and Python 2) name the module `numpy.core.multiarray`.
#[test]
fn numpy_1_module_names_are_read() {
    let bytes = std::fs::read(fixtures().join("protocol2.npy")).unwrap();
    let text = bytes.iter().map(|&b| b as char).collect::<String>();
    assert!(text.contains("numpy._core.multiarray\n"));
    let old: Vec<u8> = text
        .replace("numpy._core.multiarray\n", "numpy.core.multiarray\n")
        .chars()
        .map(|c| c as u8)
        .collect();
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("gt.npy");
    std::fs::write(&p, old).unwrap();
    let want = read_vpr_bench(&fixtures().join("protocol2.npy"), None).unwrap();
    assert_eq!(read_vpr_bench(&p, None).unwrap(), want);
}

#[test]
fn errors_name_the_file_and_what_is_wrong() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("scores.npy");
    spl_core::npy::write_f32(&p, &ndarray::Array2::<f32>::zeros((2, 2))).unwrap();
    let e = read_vpr_bench(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("scores.npy") && e.contains("object array"),
        "{e}"
    );
    // Truncate a real file inside its pickle.
    let bytes = std::fs::read(fixtures().join("lists.npy")).unwrap();
    let p = d.path().join("cut.npy");
    std::fs::write(&p, &bytes[..bytes.len() - 40]).unwrap();
    let e = read_vpr_bench(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("cut.npy") && e.contains("truncated pickle"),
        "{e}"
    );
}

/// `pickle` behind a `.npy` header of an object array.
fn npy_of(pickle: &[u8]) -> Vec<u8> {
    let dict = "{'descr': '|O', 'fortran_order': False, 'shape': (1,), }\n";
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    b.extend_from_slice(dict.as_bytes());
    b.extend_from_slice(pickle);
    b
}

/// Parses `pickle` as a ground-truth file and returns its error, which
/// must name the file and come quickly.
fn hostile(pickle: &[u8]) -> String {
    let t = std::time::Instant::now();
    let e = parse_vpr_bench(Path::new("gt_hostile.npy"), &npy_of(pickle), None)
        .unwrap_err()
        .to_string();
    assert!(
        t.elapsed().as_secs_f64() < 1.0,
        "{e}: took {:?}",
        t.elapsed()
    );
    assert!(e.contains("gt_hostile.npy"), "{e}");
    e
}

/// Numbers of the globals a numpy pickle names, for hand-made arrays.
const RECONSTRUCT: &[u8] = b"cnumpy._core.multiarray\n_reconstruct\n";

/// Deep nesting overflowed the stack (it recursed once per level).
#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let mut p = b"\x80\x02".to_vec();
    p.extend(std::iter::repeat_n(b']', 200_000));
    p.extend(std::iter::repeat_n(b'a', 199_999));
    p.push(b'.');
    let e = hostile(&p);
    assert!(e.contains("deeper than 100"), "{e}");
}

/// A list that contains itself (memo + APPEND) recursed forever.
#[test]
fn a_list_that_contains_itself_is_an_error() {
    // l = []; memo 0; l.append(l) via BINGET; also through APPENDS.
    for p in [
        &b"\x80\x02]q\x00h\x00a."[..],
        b"\x80\x02]q\x00(h\x00h\x00e.",
        b"\x80\x02]\x94(K\x00]h\x00\x86e.",
    ] {
        let e = hostile(p);
        assert!(e.contains("contains itself"), "{e}");
    }
}

/// A list of the same list, doubled sixty times through the memo,
/// expanded to 2^60 values.
#[test]
fn a_value_shared_exponentially_is_an_error_within_the_budget() {
    let mut p = b"\x80\x02K\x01".to_vec();
    for _ in 0..60 {
        // x -> (x, x)
        p.extend_from_slice(b"q\x00h\x00\x86");
    }
    p.push(b'.');
    let e = hostile(&p);
    assert!(e.contains("more values than its"), "{e}");
}

/// A range of 2^62 values, and one whose step wrapped past i64::MAX,
/// looped for ever or allocated without bound.
#[test]
fn huge_and_wrapping_ranges_are_errors() {
    let range = |args: &[u8]| {
        let mut p = b"\x80\x02c__builtin__\nrange\n(".to_vec();
        p.extend_from_slice(args);
        p.extend_from_slice(b"tR.");
        p
    };
    // range(0, 2**62); range(i64::MAX - 1, i64::MAX, 2**62).
    let big = range(b"K\x00\x8a\x08\x00\x00\x00\x00\x00\x00\x00\x40");
    let e = hostile(&big);
    assert!(e.contains("more values than its"), "{e}");
    let wrap = range(
        b"\x8a\x08\xfe\xff\xff\xff\xff\xff\xff\x7f\x8a\x08\xff\xff\xff\xff\xff\xff\xff\x7f\x8a\x08\x00\x00\x00\x00\x00\x00\x00\x40",
    );
    let (arena, root) = Machine::new(&wrap).run().unwrap();
    let v = Reader::new(&arena, wrap.len()).plain(root, 0).unwrap();
    assert_eq!(v, Plain::Seq(vec![Plain::Int(i64::MAX - 1)]));
    // Python's own lengths, negative steps included.
    for (args, want) in [
        (&b"K\x0aK\x00J\xfd\xff\xff\xff"[..], vec![10, 7, 4, 1]),
        (b"K\x00K\x0aK\x03", vec![0, 3, 6, 9]),
        (b"K\x05K\x01", vec![]),
    ] {
        let p = range(args);
        let (arena, root) = Machine::new(&p).run().unwrap();
        let v = Reader::new(&arena, p.len()).plain(root, 0).unwrap();
        assert_eq!(v, Plain::Seq(want.into_iter().map(Plain::Int).collect()));
    }
}

/// An array state `(1, shape, dtype, False, data)` with `shape` and
/// `data` as pickle bytes.
fn array(shape: &[u8], descr: &[u8], data: &[u8]) -> Vec<u8> {
    let mut p = b"\x80\x02".to_vec();
    p.extend_from_slice(RECONSTRUCT);
    p.extend_from_slice(b")R(K\x01(");
    p.extend_from_slice(shape);
    p.extend_from_slice(b"tcnumpy\ndtype\n(X");
    p.extend_from_slice(&(descr.len() as u32).to_le_bytes());
    p.extend_from_slice(descr);
    p.extend_from_slice(b"tR\x89");
    p.extend_from_slice(data);
    p.extend_from_slice(b"tb.");
    p
}

/// Shapes whose product overflows, or that declare rows of nothing
/// by the billion, allocated (or wrapped to a small product).
#[test]
fn array_shapes_that_overflow_or_expand_are_errors() {
    let huge = b"\x8a\x08\x00\x00\x00\x00\x00\x00\x00\x40"; // 2**62
    let mut shape = huge.to_vec();
    shape.extend_from_slice(b"K\x04");
    let e = hostile(&array(&shape, b"i8", b"C\x00"));
    assert!(e.contains("overflows"), "{e}");
    // 2**62 rows of zero columns: no data, but 2**62 sequences.
    let mut shape = huge.to_vec();
    shape.extend_from_slice(b"K\x00");
    let e = hostile(&array(&shape, b"i8", b"C\x00"));
    assert!(e.contains("more values than its"), "{e}");
    // 65 dimensions.
    let e = hostile(&array(
        &b"K\x01".repeat(65),
        b"i8",
        b"C\x08\x00\x00\x00\x00\x00\x00\x00\x00",
    ));
    assert!(e.contains("65 dimensions"), "{e}");
    // A real small array still reads.
    let p = array(b"K\x02", b"i1", b"C\x02\x05\xff");
    let (arena, root) = Machine::new(&p).run().unwrap();
    let v = Reader::new(&arena, p.len()).plain(root, 0).unwrap();
    assert_eq!(v, Plain::Seq(vec![Plain::Int(5), Plain::Int(-1)]));
}

/// The sizes behind the memory bound in [`Reader`]'s documentation, and
/// a file as dense as numpy writes (one value per byte of raw `u1`
/// data) within the budget.
#[test]
fn the_budget_bounds_memory_and_fits_what_numpy_writes() {
    assert!(std::mem::size_of::<Plain>() <= 32);
    assert!(std::mem::size_of::<Value>() <= 56);
    let mut data = b"B".to_vec();
    data.extend_from_slice(&5000u32.to_le_bytes());
    data.extend(std::iter::repeat_n(7u8, 5000));
    let p = array(b"M\x88\x13", b"u1", &data);
    let (arena, root) = Machine::new(&p).run().unwrap();
    let Plain::Seq(v) = Reader::new(&arena, p.len()).plain(root, 0).unwrap() else {
        panic!("not a sequence")
    };
    assert_eq!(v.len(), 5000);
    // Twice over (5000 values of a 5000-byte file shared twice) fits;
    // shared eight times it does not.
    for (times, fits) in [(2, true), (8, false)] {
        // The array memoised, then a list of `times` references to it.
        let mut q = p[..p.len() - 1].to_vec();
        q.extend_from_slice(b"q\x00(");
        q.extend(std::iter::repeat_n(b"h\x00".as_slice(), times).flatten());
        q.extend_from_slice(b"l.");
        let (arena, root) = Machine::new(&q).run().unwrap();
        let got = Reader::new(&arena, q.len()).plain(root, 0);
        assert_eq!(got.is_ok(), fits, "{times}: {got:?}");
    }
}

/// A dtype with an empty or non-ASCII code panicked on slicing it.
#[test]
fn malformed_dtypes_are_errors_not_panics() {
    for descr in [&b""[..], "é".as_bytes(), b"O\xc3\xa9"] {
        let e = hostile(&array(b"K\x01", descr, b"C\x00"));
        assert!(e.contains("dtype"), "{descr:?}: {e}");
    }
}

/// TUPLE2 reaching below a mark made the next pop-to-mark slice past
/// the stack's end.
#[test]
fn tuples_that_reach_past_a_mark_are_errors_not_panics() {
    for p in [
        &b"\x80\x02K\x01(K\x02\x86t."[..],
        b"\x80\x02(\x85.",
        b"\x80\x02K\x01K\x02(\x87l.",
    ] {
        let e = hostile(p);
        assert!(e.contains("past a mark"), "{p:?}: {e}");
    }
}

/// Issue 29's second battery: a FRAME declaring 2^64 − 1 bytes was
/// taken as a hint and the file read as an empty table.
#[test]
fn a_frame_longer_than_the_file_is_an_error() {
    let e = hostile(b"\x80\x04\x95\xff\xff\xff\xff\xff\xff\xff\xff](].");
    assert!(
        e.contains("FRAME at byte 2 declares 18446744073709551615 bytes"),
        "{e}"
    );
    // A frame that fits is read as before.
    let p = b"\x80\x04\x95\x0b\x00\x00\x00\x00\x00\x00\x00](](K\x03]K\x01aeae.";
    let got = parse_vpr_bench(Path::new("gt.npy"), &npy_of(p), Some(200)).unwrap();
    assert_eq!(got, vec![vec![], vec![], vec![], vec![1]]);
}

/// A query index of 10^15 allocated a table of 10^15 entries.
#[test]
fn a_huge_query_index_is_refused_before_any_allocation() {
    // [[10**15, [1]]]
    let p = b"\x80\x02](]q\x00(\x8a\x07\x00\x80\xc6\xa4~\x8d\x03]K\x01aeae.";
    let e = hostile(p);
    assert!(e.contains("query 1000000000000000 is past"), "{e}");
    let e = parse_vpr_bench(Path::new("gt.npy"), &npy_of(p), Some(200))
        .unwrap_err()
        .to_string();
    assert!(e.contains("the query has 200 frames"), "{e}");
    // [[3, [1]]] within 200 frames reads.
    let p = b"\x80\x02](](K\x03]K\x01aeae.";
    let got = parse_vpr_bench(Path::new("gt.npy"), &npy_of(p), Some(200)).unwrap();
    assert_eq!(got, vec![vec![], vec![], vec![], vec![1]]);
}

#[test]
fn unknown_globals_are_refused() {
    let p = b"\x80\x02cos\nsystem\nq\x00X\x02\x00\x00\x00ls\x85R.";
    let (arena, root) = Machine::new(p).run().unwrap();
    let e = Reader::new(&arena, p.len()).plain(root, 0).unwrap_err();
    assert!(e.contains("os.system"), "{e}");
}
