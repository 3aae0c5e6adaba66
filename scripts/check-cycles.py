#!/usr/bin/env python3
"""Import cycles between the files of a crate (make lint): each file's crate::/super::/self:: paths,
resolved through `pub use` re-exports to the file that defines them, then every strongly connected
set of files is printed. Usage: check-cycles.py CRATE/src [-v]; exits 1 when there is a cycle.
A rough reader (comments and strings are stripped, macros are not expanded)."""
import re, sys, pathlib
root = pathlib.Path(sys.argv[1])  # crate src dir
files = [f for f in root.rglob('*.rs') if 'bin' not in f.relative_to(root).parts]
def modpath(f):
    rel = f.relative_to(root).with_suffix('')
    parts = list(rel.parts)
    if parts == ['lib']: return ()
    if parts[-1] == 'mod': parts = parts[:-1]
    return tuple(parts)
mods = {modpath(f): f for f in files}
def strip_comments(t):
    t = re.sub(r'/\*.*?\*/', '', t, flags=re.S)
    t = re.sub(r'//[^\n]*', '', t)
    t = re.sub(r'"(\\.|[^"\\])*"', '""', t)
    return t
texts = {m: strip_comments(f.read_text()) for m, f in mods.items()}
# expand use trees
def expand(prefix, tree):
    tree = tree.strip()
    m = re.match(r'^(.*?)::\{(.*)\}$', tree, re.S)
    if m:
        head = m.group(1); body = m.group(2)
        parts=[]; depth=0; cur=''
        for c in body:
            if c=='{': depth+=1
            if c=='}': depth-=1
            if c==',' and depth==0: parts.append(cur); cur=''
            else: cur+=c
        parts.append(cur)
        out=[]
        for p in parts:
            if p.strip(): out += expand(prefix + head.split('::') , p)
        return out
    if tree.startswith('{'):
        return expand(prefix, 'x::'+tree)[0:0] + [pp for p in [tree] for pp in []]
    tree = re.sub(r'\s+as\s+\w+$', '', tree)
    return [prefix + tree.split('::')]
def abs_path(cur, segs):
    segs = [s.strip() for s in segs if s.strip()]
    if not segs: return None
    if segs[0] == 'crate': return tuple(segs[1:])
    if cur + (segs[0],) in mods: return cur + tuple(segs)
    if segs[0] == 'self': return cur + tuple(segs[1:])
    if segs[0] == 'super':
        c = cur; s = segs
        while s and s[0] == 'super': c = c[:-1]; s = s[1:]
        return c + tuple(s)
    return None
# re-exports: map (module, name) -> abs path
reexp = {}
uses = {}
for m, t in texts.items():
    lst = []
    for um in re.finditer(r'(?m)^([ \t]*)(pub(\([^)]*\))?\s+)?use\s+([^;]+);', t):
        inner = len(um.group(1)) > 0  # inside an inline module (tests): super = this file
        for segs in expand([], um.group(4)):
            if inner and segs and segs[0] == 'super': segs = ['self'] + segs[1:]
            a = abs_path(m, segs)
            if a is None: continue
            lst.append(a)
            if um.group(2): reexp[m + (a[-1],)] = a
    for pm in re.finditer(r'\b((?:crate|super|self)(?:::\w+)+)', t):
        a = abs_path(m, pm.group(1).split('::'))
        if a: lst.append(a)
    uses[m] = lst
def resolve(a, depth=0):
    # longest module prefix
    if depth > 10: return None
    if a in reexp: return resolve(reexp[a], depth+1)
    for k in range(len(a), -1, -1):
        if a[:k] in mods:
            rest = a[k:]
            if rest and (a[:k] + rest[:1]) in reexp:
                return resolve(reexp[a[:k]+rest[:1]] + rest[1:], depth+1)
            return a[:k]
    return None
edges = {}
for m, lst in uses.items():
    for a in lst:
        if a == ('*',) or a[-1:] == ('*',):
            a = a[:-1]
        r = resolve(a)
        if r is None or r == m or r == () : continue
        # test-submodule using super:: is the parent -- still a file edge
        edges.setdefault(m, {}).setdefault(r, set()).add('::'.join(a))
for m in sorted(edges):
    for r in sorted(edges[m]):
        if r in edges and m in edges[r] and m < r:
            print('CYCLE', '/'.join(m) or 'lib', '<->', '/'.join(r) or 'lib')
            print('   ', '/'.join(m), 'uses', sorted(edges[m][r]))
            print('   ', '/'.join(r), 'uses', sorted(edges[r][m]))
if '-v' in sys.argv:
    for m in sorted(edges):
        print('/'.join(m) or 'lib', '->', ', '.join('/'.join(r) for r in sorted(edges[m])))
# longer cycles via SCC
import collections
idx={}; low={}; st=[]; on=set(); sccs=[]; c=[0]
def sc(v):
    idx[v]=low[v]=c[0]; c[0]+=1; st.append(v); on.add(v)
    for w in edges.get(v,{}):
        if w not in idx: sc(w); low[v]=min(low[v],low[w])
        elif w in on: low[v]=min(low[v],idx[w])
    if low[v]==idx[v]:
        comp=[]
        while True:
            w=st.pop(); on.discard(w); comp.append(w)
            if w==v: break
        if len(comp)>1: sccs.append(comp)
for v in list(mods):
    if v not in idx: sc(v)
for s in sccs: print('SCC', sorted('/'.join(x) for x in s))
sys.exit(1 if sccs else 0)
