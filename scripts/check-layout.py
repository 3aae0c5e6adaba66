#!/usr/bin/env python3
"""Lists Rust functions longer than a limit (lines from `fn` to its closing brace), and files over a
limit, in crates/*/src (make lint; issue 30). A rough brace counter: strings, chars and comments are
skipped. Usage: check-layout.py [FN_LIMIT (150)] [FILE_LIMIT (900)]; exits 1 when one is over,
except the parsers' opcode loops listed in ALLOWED."""
import re, sys, pathlib
FN_LIMIT = int(sys.argv[1]) if len(sys.argv) > 1 else 150
FILE_LIMIT = int(sys.argv[2]) if len(sys.argv) > 2 else 900
# A parser's opcode loop reads best as one match.
ALLOWED = {('crates/spl-eval/src/pickle/machine.rs', 'run')}
fn_re = re.compile(r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+"C"\s+)?fn\s+(\w+)')
def strip(line, state):
    out = []; i = 0; n = len(line)
    while i < n:
        c = line[i]
        if state['block']:
            if line.startswith('*/', i): state['block'] = False; i += 2; continue
            i += 1; continue
        if state['raw'] is not None:
            end = '"' + '#' * state['raw']
            j = line.find(end, i)
            if j < 0: return ''.join(out)
            i = j + len(end); state['raw'] = None; continue
        if state['str']:
            if c == '\\': i += 2; continue
            if c == '"': state['str'] = False
            i += 1; continue
        if line.startswith('//', i): break
        if line.startswith('/*', i): state['block'] = True; i += 2; continue
        m = re.match(r'b?r(#*)"', line[i:])
        if m and (i == 0 or not (line[i-1].isalnum() or line[i-1] == '_')):
            state['raw'] = len(m.group(1)); i += len(m.group(0)); continue
        if c == '"': state['str'] = True; i += 1; continue
        m = re.match(r"'(\\.|[^\\'])'", line[i:])
        if m: i += len(m.group(0)); continue
        out.append(c); i += 1
    return ''.join(out)
bad = 0
for f in sorted(pathlib.Path('crates').glob('*/src/**/*.rs')):
    lines = f.read_text().splitlines()
    if len(lines) > FILE_LIMIT:
        print(f'FILE {f}: {len(lines)} lines'); bad += 1
    state = {'block': False, 'str': False, 'raw': None}
    stack = []  # (name, start, depth_at_open)
    depth = 0; pending = None
    for no, line in enumerate(lines, 1):
        m = fn_re.match(line) if not (state['block'] or state['str'] or state['raw'] is not None) else None
        code = strip(line, state)
        if m: pending = (m.group(7), no)
        for ch in code:
            if ch == '{':
                depth += 1
                if pending: stack.append((pending[0], pending[1], depth)); pending = None
            elif ch == '}':
                if stack and stack[-1][2] == depth:
                    name, start, _ = stack.pop()
                    length = no - start + 1
                    if length > FN_LIMIT and (str(f), name) not in ALLOWED:
                        print(f'FN {f}:{start} {name}: {length} lines'); bad += 1
                depth -= 1
            elif ch == ';' and pending and not stack or (ch == ';' and pending and stack and depth == stack[-1][2]):
                pending = None
sys.exit(1 if bad else 0)
