//! From the machine's arena to plain values: numpy arrays, dtypes and
//! scalars rebuilt as integers, floats and nested sequences, within bounds
//! (depth, rank, values per byte) that a file cannot talk the reader out of.

use super::machine::{kind, Value};

/// A value made plain: what the ground truth is built from.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Plain {
    Int(i64),
    Float(f64),
    /// A list, a tuple, a `range` or an array flattened to its rows.
    Seq(Vec<Plain>),
}

/// The numpy modules whose globals a numpy pickle names (numpy 1 and 2).
fn is_numpy_multiarray(m: &str) -> bool {
    matches!(m, "numpy.core.multiarray" | "numpy._core.multiarray")
}

/// numpy's `numeric` module under numpy 1's and numpy 2's names.
fn is_numpy_numeric(m: &str) -> bool {
    matches!(m, "numpy.core.numeric" | "numpy._core.numeric")
}

/// How deep values may nest: VPR-Bench's files nest 4 deep (table, row,
/// list of references, array), numpy's arrays at most 64 dimensions.
const MAX_DEPTH: usize = 100;

/// numpy's own limit on an array's dimensions (`NPY_MAXDIMS`).
const MAX_RANK: usize = 64;

/// How many values one byte of a pickle may make. numpy's own files make
/// fewer than one: an integer takes 2 bytes or more (`K` and its byte), a
/// list 2 (`]`, and its append), an array's raw `u1` data 1 per value.
const VALUES_PER_BYTE: usize = 2;

/// Turns the machine's arena into [`Plain`] values, within bounds that a
/// file cannot talk it out of: nesting at most [`MAX_DEPTH`] deep, no value
/// that contains itself, and at most [`VALUES_PER_BYTE`] values made per
/// byte of the pickle (+ 1024), so that a value shared through the memo
/// many times (a list of the same list, twice over, sixty times) cannot
/// expand past a small multiple of the file's size: a value is 32 bytes,
/// so the values take at most 64 times the pickle's size, and the machine's
/// arena (one entry of 56 bytes per opcode at most, an opcode at least one
/// byte) about as much again.
pub(super) struct Reader<'a> {
    arena: &'a [Value],
    /// The pickle's size in bytes.
    size: usize,
    /// Values still allowed to be made.
    budget: std::cell::Cell<usize>,
    /// The containers being expanded now (a cycle revisits one).
    active: std::cell::RefCell<Vec<bool>>,
}

impl<'a> Reader<'a> {
    /// A reader of `arena`, rebuilt from a pickle of `size` bytes.
    pub(super) fn new(arena: &'a [Value], size: usize) -> Self {
        Reader {
            arena,
            size,
            budget: std::cell::Cell::new(size.saturating_mul(VALUES_PER_BYTE).saturating_add(1024)),
            active: std::cell::RefCell::new(vec![false; arena.len()]),
        }
    }

    /// Takes `n` values from the budget.
    fn spend(&self, n: usize) -> std::result::Result<(), String> {
        let left = self.budget.get();
        if n > left {
            return Err(format!(
                "the pickle expands to more values than its {} bytes can hold (a value shared too often, a range or an array shape too large)",
                self.size
            ));
        }
        self.budget.set(left - n);
        Ok(())
    }

    /// Runs `f` with container `i` marked as being expanded, refusing a
    /// container met again inside itself and nesting past [`MAX_DEPTH`].
    fn enter<T>(
        &self,
        i: usize,
        depth: usize,
        f: impl FnOnce() -> std::result::Result<T, String>,
    ) -> std::result::Result<T, String> {
        if depth > MAX_DEPTH {
            return Err(format!("values nest deeper than {MAX_DEPTH} levels"));
        }
        if std::mem::replace(&mut self.active.borrow_mut()[i], true) {
            return Err(format!(
                "a {} contains itself (a cycle through the memo)",
                kind(&self.arena[i])
            ));
        }
        let out = f();
        self.active.borrow_mut()[i] = false;
        out
    }

    fn items(&self, i: usize) -> Option<&'a [usize]> {
        match &self.arena[i] {
            Value::List(v) | Value::Tuple(v) => Some(v),
            _ => None,
        }
    }

    fn text(&self, i: usize) -> Option<String> {
        match &self.arena[i] {
            Value::Str(s) => Some(s.clone()),
            Value::Bytes(b) => Some(b.iter().map(|&c| c as char).collect()),
            _ => None,
        }
    }

    fn bytes(&self, i: usize, depth: usize) -> std::result::Result<Vec<u8>, String> {
        match &self.arena[i] {
            Value::Bytes(b) => Ok(b.clone()),
            // Python 2 str read as latin-1, as numpy's own loader does.
            Value::Str(s) => s
                .chars()
                .map(|c| u8::try_from(c as u32).map_err(|_| "non-latin-1 array data".into()))
                .collect(),
            // Python 3 writing protocol 2: `_codecs.encode(text, "latin1")`.
            Value::Object { func, args, .. } => match (&self.arena[*func], self.items(*args)) {
                (Value::Global(m, n), Some([text, ..])) if m == "_codecs" && n == "encode" => {
                    self.enter(i, depth, || self.bytes(*text, depth + 1))
                }
                // ... and empty bytes as `bytes()`.
                (Value::Global(m, n), Some([]))
                    if matches!(m.as_str(), "builtins" | "__builtin__") && n == "bytes" =>
                {
                    Ok(vec![])
                }
                _ => Err("array data that is neither bytes nor _codecs.encode".into()),
            },
            other => Err(format!("array data is a {}", kind(other))),
        }
    }

    fn int(&self, i: usize) -> std::result::Result<i64, String> {
        match &self.arena[i] {
            Value::Int(v) => Ok(*v),
            Value::Bool(b) => Ok(*b as i64),
            other => Err(format!("expected an integer, found a {}", kind(other))),
        }
    }

    /// A numpy dtype object: its `descr` such as `<i8`, `|O`.
    fn dtype(&self, i: usize) -> std::result::Result<String, String> {
        let Value::Object { func, args, state } = &self.arena[i] else {
            return Err(format!(
                "expected a numpy dtype, found a {}",
                kind(&self.arena[i])
            ));
        };
        match &self.arena[*func] {
            Value::Global(m, n) if m == "numpy" && n == "dtype" => {}
            _ => return Err("expected a numpy dtype".into()),
        }
        let code = self
            .items(*args)
            .and_then(|a| a.first())
            .and_then(|&a| self.text(a))
            .ok_or("a numpy dtype without its type code")?;
        // The state tuple's second item is the byte order ('<', '>', '|', '=').
        let order = state
            .and_then(|s| self.items(s).and_then(|t| t.get(1).copied()))
            .and_then(|o| self.text(o))
            .unwrap_or_else(|| "|".into());
        let known = matches!(order.as_str(), "<" | ">" | "|" | "=")
            && !code.is_empty()
            && code.len() <= 8
            && code.chars().all(|c| c.is_ascii_alphanumeric() || c == '?');
        if !known {
            return Err(format!(
                "a numpy dtype {code:?} of byte order {order:?}, which numpy never writes"
            ));
        }
        // '=' is the writer's native order: every machine numpy runs on
        // that writes these files is little-endian.
        let order = if order == "=" { "<".to_string() } else { order };
        Ok(format!("{order}{code}"))
    }

    pub(super) fn plain(&self, i: usize, depth: usize) -> std::result::Result<Plain, String> {
        self.spend(1)?;
        match &self.arena[i] {
            Value::Int(v) => Ok(Plain::Int(*v)),
            Value::Bool(b) => Ok(Plain::Int(*b as i64)),
            Value::Float(f) => Ok(Plain::Float(*f)),
            Value::List(v) | Value::Tuple(v) => self.enter(i, depth, || {
                Ok(Plain::Seq(
                    v.iter()
                        .map(|&x| self.plain(x, depth + 1))
                        .collect::<std::result::Result<_, _>>()?,
                ))
            }),
            Value::Object { func, args, state } => {
                let Value::Global(m, n) = &self.arena[*func] else {
                    return Err("a pickled call of something that is not a global".into());
                };
                match (m.as_str(), n.as_str()) {
                    (m, "_reconstruct") if is_numpy_multiarray(m) => {
                        let s = state.ok_or("a numpy array without its state")?;
                        self.enter(i, depth, || self.array(s, depth + 1))
                    }
                    // Protocol 5: `_frombuffer(buffer, dtype, shape, order)`.
                    (m, "_frombuffer") if is_numpy_numeric(m) => {
                        let a = self.items(*args).ok_or("_frombuffer without arguments")?;
                        let [buf, dt, shape, order] = a else {
                            return Err(format!("_frombuffer of {} arguments (need 4)", a.len()));
                        };
                        self.enter(i, depth, || {
                            let (shape, count) = self.shape(*shape)?;
                            let fortran = match self.text(*order).as_deref() {
                                Some("C") => false,
                                Some("F") => true,
                                other => return Err(format!("_frombuffer of order {other:?}")),
                            };
                            let descr = self.dtype(*dt)?;
                            if descr[1..].starts_with('O') {
                                return Err("_frombuffer of an object dtype".into());
                            }
                            let flat = decode(&descr, &self.bytes(*buf, depth + 1)?)?;
                            self.spend(flat.len())?;
                            if flat.len() != count {
                                return Err(format!(
                                    "array of shape {shape:?} holds {} elements",
                                    flat.len()
                                ));
                            }
                            Ok(nest(flat, &shape, fortran))
                        })
                    }
                    (m, "scalar") if is_numpy_multiarray(m) => {
                        let a = self.items(*args).ok_or("numpy scalar without arguments")?;
                        let (&dt, &raw) = (
                            a.first().ok_or("numpy scalar without a dtype")?,
                            a.get(1).ok_or("numpy scalar without its bytes")?,
                        );
                        let v = decode(&self.dtype(dt)?, &self.bytes(raw, depth + 1)?)?;
                        if v.len() != 1 {
                            return Err(format!("a numpy scalar of {} values", v.len()));
                        }
                        Ok(v.into_iter().next().expect("one value"))
                    }
                    ("builtins" | "__builtin__", "range" | "xrange") => {
                        let a = self.items(*args).ok_or("range without arguments")?;
                        let a: Vec<i64> =
                            a.iter().map(|&x| self.int(x)).collect::<std::result::Result<_, _>>()?;
                        let (start, stop, step) = match a.as_slice() {
                            [stop] => (0, *stop, 1),
                            [start, stop] => (*start, *stop, 1),
                            [start, stop, step] if *step != 0 => (*start, *stop, *step),
                            _ => return Err("a range with bad arguments".into()),
                        };
                        // Python's len(range(...)), in i128 so that nothing wraps.
                        let (start, stop, step) = (start as i128, stop as i128, step as i128);
                        let len = if step > 0 {
                            (stop - start + step - 1).div_euclid(step)
                        } else {
                            (start - stop - step - 1).div_euclid(-step)
                        }
                        .max(0);
                        let len = usize::try_from(len)
                            .map_err(|_| format!("a range of {len} values"))?;
                        self.spend(len)?;
                        Ok(Plain::Seq(
                            (0..len as i128)
                                .map(|k| Plain::Int((start + k * step) as i64))
                                .collect(),
                        ))
                    }
                    (m, n) => Err(format!(
                        "the pickle calls {m}.{n}, which is not part of a numpy array of numbers and lists"
                    )),
                }
            }
            other => Err(format!("unexpected {} in the array", kind(other))),
        }
    }

    /// An array's shape tuple, and how many elements it holds; the
    /// sequences `nest` will make are counted against the budget first.
    fn shape(&self, shape: usize) -> std::result::Result<(Vec<usize>, usize), String> {
        let shape = self
            .items(shape)
            .ok_or("a numpy array shape that is not a tuple")?;
        if shape.len() > MAX_RANK {
            return Err(format!(
                "a numpy array of {} dimensions (numpy allows {MAX_RANK})",
                shape.len()
            ));
        }
        let shape: Vec<usize> = shape
            .iter()
            .map(|&x| {
                self.int(x)
                    .and_then(|v| usize::try_from(v).map_err(|_| "negative dimension".into()))
            })
            .collect::<std::result::Result<_, String>>()?;
        // Every sequence `nest` makes, before anything is decoded: the
        // product of each prefix of the shape, summed (checked).
        let mut sequences = 0usize;
        let mut prefix = 1usize;
        for &d in &shape {
            sequences = sequences
                .checked_add(prefix)
                .ok_or("an array shape whose size overflows")?;
            prefix = prefix
                .checked_mul(d)
                .ok_or_else(|| format!("an array of shape {shape:?}, whose size overflows"))?;
        }
        self.spend(sequences)?;
        Ok((shape, prefix))
    }

    /// An array's `__setstate__` tuple `(version, shape, dtype, fortran,
    /// data)` as nested sequences along its first axis.
    fn array(&self, state: usize, depth: usize) -> std::result::Result<Plain, String> {
        let s = self
            .items(state)
            .ok_or("a numpy array state that is not a tuple")?;
        let [_, shape, dtype, fortran, data] = s else {
            return Err(format!("a numpy array state of {} items (need 5)", s.len()));
        };
        let (shape, count) = self.shape(*shape)?;
        let fortran = self.int(*fortran)? != 0;
        let descr = self.dtype(*dtype)?;
        // `|O` or `|O8`: a list of Python objects; anything else raw numbers.
        let objects = descr[1..].starts_with('O');
        let flat: Vec<Plain> = if objects {
            let items = self
                .items(*data)
                .ok_or("object array data that is not a list")?;
            if items.len() != count {
                return Err(format!(
                    "array of shape {shape:?} holds {} elements",
                    items.len()
                ));
            }
            self.enter(*data, depth, || {
                items
                    .iter()
                    .map(|&x| self.plain(x, depth + 1))
                    .collect::<std::result::Result<_, _>>()
            })?
        } else {
            let v = decode(&descr, &self.bytes(*data, depth)?)?;
            self.spend(v.len())?;
            v
        };
        if flat.len() != count {
            return Err(format!(
                "array of shape {shape:?} holds {} elements",
                flat.len()
            ));
        }
        // numpy pickles an object array's items in C order whatever its
        // layout (its iterator's order), and raw numbers in memory order.
        Ok(nest(flat, &shape, fortran && !objects))
    }
}

/// `flat` (C or Fortran order; as many values as `shape` holds, whose size
/// the caller checked) as nested sequences of `shape`.
pub(super) fn nest(flat: Vec<Plain>, shape: &[usize], fortran: bool) -> Plain {
    fn build(items: &mut impl Iterator<Item = Plain>, shape: &[usize]) -> Plain {
        match shape.split_first() {
            None => items.next().expect("as many values as the shape holds"),
            Some((&n, rest)) => Plain::Seq((0..n).map(|_| build(items, rest)).collect()),
        }
    }
    if shape.is_empty() {
        return flat.into_iter().next().unwrap_or(Plain::Seq(vec![]));
    }
    if !fortran || shape.len() < 2 {
        return build(&mut flat.into_iter(), shape);
    }
    // Fortran order: element (i0, i1, …) at i0 + n0·(i1 + n1·(…)); visit the
    // elements in C order and take each from its Fortran place.
    let mut strides = vec![1usize; shape.len()];
    for d in 1..shape.len() {
        strides[d] = strides[d - 1] * shape[d - 1];
    }
    let mut index = vec![0usize; shape.len()];
    let c_order = (0..flat.len()).map(|_| {
        let at: usize = index.iter().zip(&strides).map(|(i, s)| i * s).sum();
        for d in (0..shape.len()).rev() {
            index[d] += 1;
            if index[d] < shape[d] {
                break;
            }
            index[d] = 0;
        }
        flat[at].clone()
    });
    build(&mut c_order.collect::<Vec<_>>().into_iter(), shape)
}

/// Numbers from raw array bytes of dtype `descr` (`<i8`, `>i4`, `|u1`, `<f8`…).
pub(super) fn decode(descr: &str, raw: &[u8]) -> std::result::Result<Vec<Plain>, String> {
    let (order, code) = descr
        .split_at_checked(1)
        .ok_or_else(|| format!("unsupported dtype {descr:?}"))?;
    let big = order == ">";
    let (kind, size): (char, usize) = match code {
        "b1" | "?" => ('u', 1),
        c => {
            let mut ch = c.chars();
            let k = ch.next().ok_or("empty dtype")?;
            (
                k,
                ch.as_str()
                    .parse()
                    .map_err(|_| format!("unsupported dtype {descr:?}"))?,
            )
        }
    };
    if !matches!((kind, size), ('i' | 'u', 1 | 2 | 4 | 8) | ('f', 4 | 8)) {
        return Err(format!(
            "unsupported dtype {descr:?} (need integers or floats)"
        ));
    }
    if raw.len() % size != 0 {
        return Err(format!("{} bytes of {descr} data", raw.len()));
    }
    Ok(raw
        .chunks(size)
        .map(|c| {
            let mut b = [0u8; 8];
            if big {
                for (i, &x) in c.iter().rev().enumerate() {
                    b[i] = x;
                }
            } else {
                b[..size].copy_from_slice(c);
            }
            let u = u64::from_le_bytes(b);
            match (kind, size) {
                ('f', 4) => Plain::Float(f32::from_bits(u as u32) as f64),
                ('f', _) => Plain::Float(f64::from_bits(u)),
                ('i', _) => {
                    let shift = 64 - 8 * size as u32;
                    Plain::Int(((u << shift) as i64) >> shift)
                }
                _ => Plain::Int(u as i64),
            }
        })
        .collect())
}

pub(super) fn as_index(p: &Plain) -> std::result::Result<usize, String> {
    match p {
        Plain::Int(v) => usize::try_from(*v).map_err(|_| format!("negative index {v}")),
        Plain::Float(f) if f.fract() == 0.0 && *f >= 0.0 && *f < 1e15 => Ok(*f as usize),
        Plain::Float(f) => Err(format!("index {f} is not a whole number")),
        Plain::Seq(v) if v.len() == 1 => as_index(&v[0]),
        Plain::Seq(_) => Err("a list where an index was expected".into()),
    }
}
