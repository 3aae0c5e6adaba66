//! The pickle machine: runs a pickle's opcodes (protocols 2–5) into an
//! arena of [`Value`]s, executing nothing; `plain.rs` makes the result
//! plain numbers and sequences.

use std::collections::HashMap;

/// A rebuilt Python value. Containers hold indices into the machine's arena,
/// so that a memoised list appended to later is seen with its items.
#[derive(Debug, Clone)]
pub(super) enum Value {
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
pub(super) struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    arena: Vec<Value>,
    stack: Vec<usize>,
    marks: Vec<usize>,
    memo: HashMap<u64, usize>,
}

impl<'a> Machine<'a> {
    pub(super) fn new(data: &'a [u8]) -> Self {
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

    pub(super) fn run(mut self) -> std::result::Result<(Vec<Value>, usize), String> {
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
pub(super) fn long_le(b: &[u8]) -> std::result::Result<i64, String> {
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

pub(super) fn kind(v: &Value) -> &'static str {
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
