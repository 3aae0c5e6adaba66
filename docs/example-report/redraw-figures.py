#!/usr/bin/env python3
"""Redraws the example report's sweep and latency figures from the points CSVs beside them, in the
current figure style (issue 34), with `spl-eval plot-sweep` / `plot-latency`; titles, axis labels and
level captions are read from REPORT.md as `spl reproduce` wrote them. Under position noise and drift
the methods whose AUC is the same at every level (they read no positions) are drawn as reference
lines, as the report does. The PNGs are re-encoded to 256 colours with pngquant when it is installed.

Usage, from the repository root after `cargo build --release -p spl-eval`:
    python3 docs/example-report/redraw-figures.py [SPL_EVAL (target/release/spl-eval)]
The PR, AUC-against-tolerance and strip figures need the run's evaluations (metrics.json), which the
example report does not keep: they are not redrawn."""
import csv, os, re, shutil, subprocess, sys, tempfile

here = 'docs/example-report'
spl_eval = sys.argv[1] if len(sys.argv) > 1 else 'target/release/spl-eval'
report = open(f'{here}/REPORT.md', encoding='utf-8').read().splitlines()
# The sweeps' experiment ids, by the titles the report gives them.
ids = {'Gardens Point D-L→N-R': 'gp-dl-nr', 'Nordland 0.1 fps summer→winter': 'nordland-summer-winter'}
tmp = tempfile.mkdtemp()
quant = shutil.which('pngquant')


def place(png, dst):
    if quant:
        subprocess.run([quant, '--force', '--quality', '70-95', '--output', dst, png], check=True)
    else:
        shutil.copyfile(png, dst)


for i, line in enumerate(report):
    m = re.match(r'^### (.*) — (.*)$', line)
    if not m or m.group(1) not in ids:
        continue
    title, x_label = m.group(1), m.group(2)
    levels = report[i + 2]
    assert levels.startswith('Levels: '), levels
    describe = levels[len('Levels: '):].rstrip('.')
    key = 'noise' if 'noise' in x_label else 'drift' if 'drift' in x_label else 'speed'
    for t in (2, 10):
        stem = f'{ids[title]}-{key}-tol{t}'
        points = f'{here}/figures/sweeps/{stem}.csv'
        aucs = {}
        for row in csv.DictReader(open(points, encoding='utf-8')):
            aucs.setdefault(row['method'], []).append(row['auc'])
        refs = [] if key == 'speed' else [
            m for m, v in aucs.items() if len(v) > 1 and all(x == v[0] for x in v)]
        cmd = [spl_eval, 'plot-sweep', points, '--x-column', key, '--x-label', x_label,
               '--title', f'{title}: AUC at ±{t} frames', '--stem', stem,
               '--caption', f'levels: {describe}', '--out', tmp, '--force']
        for r in refs:
            cmd += ['--reference', r]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        place(f'{tmp}/{stem}.png', f'{here}/figures/sweeps/{stem}.png')
subprocess.run([spl_eval, 'plot-latency', f'{here}/figures/latency.csv', '--caption',
                'Nordland 64×32 summer→winter, 3,576 frames, AUC at ±2 frames; pixel descriptors '
                '(no CNN); CPU, this machine', '--out', f'{tmp}/latency', '--force'],
               check=True, stdout=subprocess.DEVNULL)
place(f'{tmp}/latency/auc_vs_latency.png', f'{here}/figures/latency/auc_vs_latency.png')
shutil.rmtree(tmp)
