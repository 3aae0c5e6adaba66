//! Reading the pickled object arrays that numpy writes with
//! `np.save(..., allow_pickle=True)`, without Python: enough of the pickle
//! machine (protocols 2–5, as numpy and Python 2's `cPickle` write them) to
//! rebuild nested lists, tuples, integers and numpy arrays and scalars.
//!
//! The one use here is VPR-Bench's ground truth (`ground_truth_new.npy`): an
//! object array of rows `[query index, list of correct reference indices]`,
//! read by [`read_vpr_bench`]. Nothing is executed: a global other than the
//! handful numpy's own pickles name (array reconstruction, dtypes, scalars,
//! `range`, `_codecs.encode`) is an error.

use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// A rebuilt Python value. Containers hold indices into the machine's arena,
/// so that a memoised list appended to later is seen with its items.
#[derive(Debug, Clone)]
enum Value {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Vec<u8>),
    List(Vec<usize>),
    Tuple(Vec<usize>),
    Dict(Vec<(usize, usize)>),
    Global(String, String),
    /// `func(*args)`, with the state a later `BUILD` gave it.
    Object {
        func: usize,
        args: usize,
        state: Option<usize>,
    },
}

/// The pickle machine: an arena of values, the stack (arena indices) with
/// its marks, and the memo.
struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    arena: Vec<Value>,
    stack: Vec<usize>,
    marks: Vec<usize>,
    memo: HashMap<u64, usize>,
}

impl<'a> Machine<'a> {
    fn new(data: &'a [u8]) -> Self {
        Machine {
            data,
            pos: 0,
            arena: Vec::new(),
            stack: Vec::new(),
            marks: Vec::new(),
            memo: HashMap::new(),
        }
    }

    fn take(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| format!("truncated pickle: {n} bytes wanted at byte {}", self.pos))?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u8(&mut self) -> std::result::Result<u8, String> {
        Ok(self.take(1)?[0])
    }

    fn le(&mut self, n: usize) -> std::result::Result<u64, String> {
        let b = self.take(n)?;
        Ok(b.iter().rev().fold(0u64, |acc, &x| (acc << 8) | x as u64))
    }

    fn line(&mut self) -> std::result::Result<&'a str, String> {
        let rest = &self.data[self.pos..];
        let n = rest
            .iter()
            .position(|&c| c == b'\n')
            .ok_or("truncated pickle: a text argument has no newline")?;
        self.pos += n + 1;
        std::str::from_utf8(&rest[..n]).map_err(|_| "a text argument is not UTF-8".to_string())
    }

    fn push(&mut self, v: Value) {
        self.arena.push(v);
        self.stack.push(self.arena.len() - 1);
    }

    fn pop(&mut self) -> std::result::Result<usize, String> {
        if self.marks.last().is_some_and(|&m| m >= self.stack.len()) {
            return Err("pickle pops past a mark".into());
        }
        self.stack
            .pop()
            .ok_or_else(|| "pickle stack underflow".into())
    }

    fn top(&self) -> std::result::Result<usize, String> {
        self.stack
            .last()
            .copied()
            .ok_or_else(|| "pickle stack underflow".into())
    }

    /// The items above the last mark, removing them and the mark.
    fn pop_mark(&mut self) -> std::result::Result<Vec<usize>, String> {
        let m = self.marks.pop().ok_or("pickle has no mark to pop to")?;
        if m > self.stack.len() {
            return Err("pickle pops past a mark".into());
        }
        Ok(self.stack.split_off(m))
    }

    fn extend_list(&mut self, items: Vec<usize>) -> std::result::Result<(), String> {
        let t = self.top()?;
        match &mut self.arena[t] {
            Value::List(v) => {
                v.extend(items);
                Ok(())
            }
            other => Err(format!("APPEND to a {} (not a list)", kind(other))),
        }
    }

    fn run(mut self) -> std::result::Result<(Vec<Value>, usize), String> {
        loop {
            let at = self.pos;
            let op = self.u8()?;
            match op {
                0x80 => {
                    let proto = self.u8()?;
                    if proto > 5 {
                        return Err(format!("pickle protocol {proto} (need 2 to 5)"));
                    }
                }
                0x95 => {
                    // FRAME: the next n bytes are one frame; as Python's
                    // unpickler, a frame longer than the data left is refused.
                    let n = self.le(8)?;
                    let left = (self.data.len() - self.pos) as u64;
                    if n > left {
                        return Err(format!(
                            "truncated pickle: FRAME at byte {at} declares {n} bytes, but {left} remain"
                        ));
                    }
                }
                b'.' => {
                    let root = self.pop()?;
                    return Ok((self.arena, root));
                }
                b'(' => self.marks.push(self.stack.len()),
                b'0' => {
                    self.pop()?;
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let t = self.top()?;
                    self.stack.push(t);
                }
                b'N' => self.push(Value::None),
                0x88 => self.push(Value::Bool(true)),
                0x89 => self.push(Value::Bool(false)),
                b'K' => {
                    let v = self.u8()? as i64;
                    self.push(Value::Int(v));
                }
                b'M' => {
                    let v = self.le(2)? as i64;
                    self.push(Value::Int(v));
                }
                b'J' => {
                    let v = self.le(4)? as u32 as i32 as i64;
                    self.push(Value::Int(v));
                }
                0x8a | 0x8b => {
                    let n = if op == 0x8a {
                        self.u8()? as usize
                    } else {
                        self.le(4)? as usize
                    };
                    let b = self.take(n)?;
                    self.push(Value::Int(long_le(b)?));
                }
                b'I' => {
                    let t = self.line()?;
                    let v = match t {
                        "01" => Value::Bool(true),
                        "00" => Value::Bool(false),
                        _ => Value::Int(t.parse().map_err(|_| format!("bad INT {t:?}"))?),
                    };
                    self.push(v);
                }
                b'L' => {
                    let t = self.line()?;
                    let t = t.strip_suffix('L').unwrap_or(t);
                    self.push(Value::Int(t.parse().map_err(|_| format!("bad LONG {t:?}"))?));
                }
                b'G' => {
                    let b = self.take(8)?;
                    let v = f64::from_be_bytes(b.try_into().expect("8 bytes"));
                    self.push(Value::Float(v));
                }
                b'F' => {
                    let t = self.line()?;
                    self.push(Value::Float(
                        t.parse().map_err(|_| format!("bad FLOAT {t:?}"))?,
                    ));
                }
                // Text: BINUNICODE, SHORT_BINUNICODE, BINUNICODE8.
                b'X' | 0x8c | 0x8d => {
                    let n = match op {
                        b'X' => self.le(4)?,
                        0x8c => self.u8()? as u64,
                        _ => self.le(8)?,
                    } as usize;
                    let b = self.take(n)?;
                    let s = std::str::from_utf8(b)
                        .map_err(|_| "a pickled string is not UTF-8".to_string())?;
                    self.push(Value::Str(s.to_string()));
                }
                // Bytes: BINSTRING and SHORT_BINSTRING (Python 2's str, read as
                // numpy reads them, latin-1 bytes), BINBYTES, SHORT_BINBYTES,
                // BINBYTES8, BYTEARRAY8.
                b'T' | b'U' | b'B' | b'C' | 0x8e | 0x96 => {
                    let n = match op {
                        b'T' | b'B' => self.le(4)?,
                        b'U' | b'C' => self.u8()? as u64,
                        _ => self.le(8)?,
                    } as usize;
                    let b = self.take(n)?.to_vec();
                    self.push(Value::Bytes(b));
                }
                b')' => self.push(Value::Tuple(vec![])),
                0x85..=0x87 => {
                    let n = (op - 0x84) as usize;
                    let floor = self.marks.last().copied().unwrap_or(0);
                    if self.stack.len() < floor + n {
                        return Err(format!(
                            "TUPLE{n} at byte {at} takes {n} item(s) past a mark or the stack's bottom"
                        ));
                    }
                    let items = self.stack.split_off(self.stack.len() - n);
                    self.push(Value::Tuple(items));
                }
                b't' => {
                    let items = self.pop_mark()?;
                    self.push(Value::Tuple(items));
                }
                b']' => self.push(Value::List(vec![])),
                b'l' => {
                    let items = self.pop_mark()?;
                    self.push(Value::List(items));
                }
                b'a' => {
                    let v = self.pop()?;
                    self.extend_list(vec![v])?;
                }
                b'e' => {
                    let items = self.pop_mark()?;
                    self.extend_list(items)?;
                }
                b'}' => self.push(Value::Dict(vec![])),
                b'd' => {
                    let items = self.pop_mark()?;
                    let pairs = pairs(items)?;
                    self.push(Value::Dict(pairs));
                }
                b's' | b'u' => {
                    let items = if op == b's' {
                        let v = self.pop()?;
                        let k = self.pop()?;
                        vec![k, v]
                    } else {
                        self.pop_mark()?
                    };
                    let new = pairs(items)?;
                    let t = self.top()?;
                    match &mut self.arena[t] {
                        Value::Dict(d) => d.extend(new),
                        other => return Err(format!("SETITEM on a {}", kind(other))),
                    }
                }
                b'c' => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    self.push(Value::Global(module, name));
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (&self.arena[module], &self.arena[name]) {
                        (Value::Str(m), Value::Str(n)) => {
                            let g = Value::Global(m.clone(), n.clone());
                            self.push(g);
                        }
                        _ => return Err("STACK_GLOBAL without two strings".into()),
                    }
                }
                b'R' | 0x81 => {
                    let args = self.pop()?;
                    let func = self.pop()?;
                    self.push(Value::Object {
                        func,
                        args,
                        state: None,
                    });
                }
                b'b' => {
                    let state = self.pop()?;
                    let t = self.top()?;
                    match &mut self.arena[t] {
                        Value::Object { state: s, .. } => *s = Some(state),
                        other => return Err(format!("BUILD on a {}", kind(other))),
                    }
                }
                0x94 => {
                    let t = self.top()?;
                    let k = self.memo.len() as u64;
                    self.memo.insert(k, t);
                }
                b'q' | b'r' | b'p' => {
                    let k = match op {
                        b'q' => self.u8()? as u64,
                        b'r' => self.le(4)?,
                        _ => {
                            let t = self.line()?;
                            t.parse().map_err(|_| format!("bad PUT {t:?}"))?
                        }
                    };
                    let t = self.top()?;
                    self.memo.insert(k, t);
                }
                b'h' | b'j' | b'g' => {
                    let k = match op {
                        b'h' => self.u8()? as u64,
                        b'j' => self.le(4)?,
                        _ => {
                            let t = self.line()?;
                            t.parse().map_err(|_| format!("bad GET {t:?}"))?
                        }
                    };
                    let v = *self
                        .memo
                        .get(&k)
                        .ok_or_else(|| format!("memo entry {k} read before it was written"))?;
                    self.stack.push(v);
                }
                other => {
                    return Err(format!(
                        "unsupported pickle opcode 0x{other:02x} at byte {at} (not one numpy writes for object arrays)"
                    ))
                }
            }
        }
    }
}

fn pairs(items: Vec<usize>) -> std::result::Result<Vec<(usize, usize)>, String> {
    if items.len() % 2 != 0 {
        return Err("a dict with an odd number of items".into());
    }
    Ok(items.chunks(2).map(|c| (c[0], c[1])).collect())
}

/// A little-endian two's-complement integer (LONG1/LONG4).
fn long_le(b: &[u8]) -> std::result::Result<i64, String> {
    if b.len() > 8 {
        return Err(format!("an integer of {} bytes does not fit i64", b.len()));
    }
    if b.is_empty() {
        return Ok(0);
    }
    let neg = b[b.len() - 1] & 0x80 != 0;
    let mut v: u64 = if neg { u64::MAX } else { 0 };
    for (i, &x) in b.iter().enumerate() {
        v &= !(0xffu64 << (8 * i));
        v |= (x as u64) << (8 * i);
    }
    Ok(v as i64)
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::None => "None",
        Value::Bool(_) => "bool",
        Value::Int(_) => "int",
        Value::Float(_) => "float",
        Value::Str(_) => "str",
        Value::Bytes(_) => "bytes",
        Value::List(_) => "list",
        Value::Tuple(_) => "tuple",
        Value::Dict(_) => "dict",
        Value::Global(..) => "global",
        Value::Object { .. } => "object",
    }
}

/// A value made plain: what the ground truth is built from.
#[derive(Debug, Clone, PartialEq)]
enum Plain {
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
struct Reader<'a> {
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
    fn new(arena: &'a [Value], size: usize) -> Self {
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

    fn plain(&self, i: usize, depth: usize) -> std::result::Result<Plain, String> {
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
fn nest(flat: Vec<Plain>, shape: &[usize], fortran: bool) -> Plain {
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
fn decode(descr: &str, raw: &[u8]) -> std::result::Result<Vec<Plain>, String> {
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

fn as_index(p: &Plain) -> std::result::Result<usize, String> {
    match p {
        Plain::Int(v) => usize::try_from(*v).map_err(|_| format!("negative index {v}")),
        Plain::Float(f) if f.fract() == 0.0 && *f >= 0.0 && *f < 1e15 => Ok(*f as usize),
        Plain::Float(f) => Err(format!("index {f} is not a whole number")),
        Plain::Seq(v) if v.len() == 1 => as_index(&v[0]),
        Plain::Seq(_) => Err("a list where an index was expected".into()),
    }
}

/// The most query frames a ground-truth table may name when the caller does
/// not say how many the query has: no traversal has a million frames, and a
/// table that long (24 MB) is the most a file can make this reader allocate.
pub const MAX_QUERY_FRAMES: usize = 1 << 20;

/// Reads a VPR-Bench ground-truth file: [`parse_vpr_bench`] of its bytes.
pub fn read_vpr_bench(path: &Path, n_query: Option<usize>) -> Result<Vec<Vec<usize>>> {
    let bytes = std::fs::read(path).map_err(|e| spl_core::Error::io(path, e))?;
    parse_vpr_bench(path, &bytes, n_query)
}

/// Reads the bytes of a VPR-Bench ground-truth file (`path` names it in
/// errors): a `.npy` object array whose rows are `[query index, correct
/// reference index or list of them]` (numpy's pickle, from Python 2 or 3,
/// numpy 1 or 2). Returns, per query index, its sorted, deduplicated
/// correct reference indices; the vector is as long as the largest query
/// index + 1, and a query not listed has none.
///
/// A query index must be below `n_query` (the query's frames) when it is
/// given, below [`MAX_QUERY_FRAMES`] when not; it is checked before
/// anything is allocated for it.
///
/// Errors name the file and the row: not a pickled object array, a row that
/// is not a pair, a query listed twice or out of range, negative or
/// fractional indices; and anything in the pickle that is malformed or
/// declares more than the file holds.
pub fn parse_vpr_bench(
    path: &Path,
    bytes: &[u8],
    n_query: Option<usize>,
) -> Result<Vec<Vec<usize>>> {
    let bad = |reason: String| Error::Parse {
        path: path.into(),
        line: 0,
        reason,
    };
    let h = spl_core::npy::raw_header(path, bytes)?;
    if h.descr != "|O" {
        return Err(bad(format!(
            "dtype {:?}: a VPR-Bench ground truth is an object array ('|O', saved with allow_pickle=True)",
            h.descr
        )));
    }
    let pickle = &bytes[h.data_offset..];
    let (arena, root) = Machine::new(pickle)
        .run()
        .map_err(|e| bad(format!("reading its pickle: {e}")))?;
    let table = Reader::new(&arena, pickle.len())
        .plain(root, 0)
        .map_err(|e| bad(format!("reading its pickle: {e}")))?;
    let Plain::Seq(rows) = table else {
        return Err(bad("the array is not a table of rows".into()));
    };
    let limit = n_query.unwrap_or(MAX_QUERY_FRAMES);
    let mut out: Vec<Option<Vec<usize>>> = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let row_err = |r: String| bad(format!("row {i}: {r}"));
        let Plain::Seq(pair) = row else {
            return Err(row_err("expected [query, references]".into()));
        };
        let [q, refs] = pair.as_slice() else {
            return Err(row_err(format!(
                "expected [query, references], got {} items",
                pair.len()
            )));
        };
        let q = as_index(q).map_err(|e| row_err(format!("query: {e}")))?;
        if q >= limit {
            return Err(row_err(match n_query {
                Some(n) => format!("query {q} is listed, but the query has {n} frames (0..{n})"),
                None => {
                    format!("query {q} is past any traversal's frames (at most {MAX_QUERY_FRAMES})")
                }
            }));
        }
        let mut refs: Vec<usize> = match refs {
            Plain::Seq(v) => v
                .iter()
                .map(as_index)
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| row_err(format!("references: {e}")))?,
            one => vec![as_index(one).map_err(|e| row_err(format!("reference: {e}")))?],
        };
        refs.sort_unstable();
        refs.dedup();
        if q >= out.len() {
            out.resize(q + 1, None);
        }
        if out[q].replace(refs).is_some() {
            return Err(row_err(format!("query {q} listed twice")));
        }
    }
    Ok(out.into_iter().map(Option::unwrap_or_default).collect())
}

#[cfg(test)]
mod tests {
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
}
