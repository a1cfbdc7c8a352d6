#!/usr/bin/env python3
"""The dependency graph of sinew's top-level modules, from `crate::` paths outside
`#[cfg(test)]` items, its strongly connected components (import cycles), functions longer
than a limit, and modules of the lower layers that name `Problem`.

Usage: tools/layers/deps.py [--src src] [--max-fn-lines 200] [--check]
With --check it exits 1 on a cycle, an over-long function or a `Problem` below the set-up
layer (the layer order is LAYERS below)."""
import argparse, os, re, sys

# The layers below the set-up layer (numerics, core types, algorithms): none may name
# `Problem`, the validated aggregate of the set-up layer.
BELOW_SETUP = {'error', 'math', 'qp', 'model', 'control', 'resolver', 'sim', 'static_opt', 'dynamics'}


def strip_comments_and_tests(text):
    # Remove line comments (keep strings simple: sinew's sources have no `//` inside strings
    # that matter for paths) and block comments.
    text = re.sub(r'/\*.*?\*/', '', text, flags=re.S)
    out = []
    for line in text.split('\n'):
        i = line.find('//')
        out.append(line if i < 0 else line[:i])
    text = '\n'.join(out)
    # Drop `#[cfg(test)]` items: the attribute, then the next item up to its matching brace
    # (or semicolon).
    res, i = [], 0
    pat = re.compile(r'#\[cfg\(test\)\]')
    while True:
        m = pat.search(text, i)
        if not m:
            res.append(text[i:]); break
        res.append(text[i:m.start()])
        j = m.end(); depth = 0
        while j < len(text):
            c = text[j]
            if c == '{': depth += 1
            elif c == '}':
                depth -= 1
                if depth == 0: j += 1; break
            elif c == ';' and depth == 0: j += 1; break
            j += 1
        i = j
    return ''.join(res)

def top_module(src, path):
    rel = os.path.relpath(path, src)
    parts = rel.split(os.sep)
    if parts[0] == 'bin': return 'bin'
    if parts[0] in ('lib.rs', 'main.rs'): return parts[0][:-3]
    return parts[0][:-3] if parts[0].endswith('.rs') else parts[0]

def use_targets(text):
    """Top-level module names referenced through `crate::`, including grouped uses."""
    targets = set()
    for m in re.finditer(r'\bcrate::(\{)?', text):
        if m.group(1):
            # use crate::{a::b, c, d::{e, f}}: the first segment of each top-level entry.
            j = m.end(); depth = 1; start = j; items = []
            while j < len(text) and depth:
                c = text[j]
                if c == '{': depth += 1
                elif c == '}':
                    depth -= 1
                    if depth == 0: items.append(text[start:j]); break
                elif c == ',' and depth == 1:
                    items.append(text[start:j]); start = j + 1
                j += 1
            for it in items:
                name = re.match(r'\s*([A-Za-z_][A-Za-z0-9_]*)', it)
                if name: targets.add(name.group(1))
        else:
            name = re.match(r'([A-Za-z_][A-Za-z0-9_]*)', text[m.end():])
            if name: targets.add(name.group(1))
    return targets

def tarjan(graph):
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]
    def strong(v):
        index[v] = low[v] = counter[0]; counter[0] += 1; stack.append(v); on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w); low[v] = min(low[v], low[w])
            elif w in on: low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop(); on.discard(w); comp.append(w)
                if w == v: break
            comps.append(sorted(comp))
    for v in list(graph):
        if v not in index: strong(v)
    return comps

def long_functions(text, limit):
    found = []
    lines = text.split('\n')
    fn = re.compile(r'^\s*(pub(\([a-z]+\))?\s+)?(const\s+)?(unsafe\s+)?fn\s+([A-Za-z0-9_]+)')
    for i, line in enumerate(lines):
        m = fn.match(line)
        if not m: continue
        depth, started, j = 0, False, i
        while j < len(lines):
            for c in lines[j]:
                if c == '{': depth += 1; started = True
                elif c == '}': depth -= 1
            if started and depth <= 0: break
            if not started and lines[j].rstrip().endswith(';'): break
            j += 1
        if started and j - i + 1 > limit:
            found.append((m.group(5), i + 1, j - i + 1))
    return found

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--src', default=os.path.join(os.path.dirname(__file__), '..', '..', 'src'))
    ap.add_argument('--max-fn-lines', type=int, default=200)
    ap.add_argument('--check', action='store_true')
    ap.add_argument('--graph', action='store_true')
    a = ap.parse_args()
    src = os.path.normpath(a.src)
    graph, problem_users, lines_total, longs = {}, {}, 0, []
    for root, _, files in os.walk(src):
        for f in files:
            if not f.endswith('.rs'): continue
            p = os.path.join(root, f)
            raw = open(p, encoding='utf-8').read()
            lines_total += raw.count('\n')
            text = strip_comments_and_tests(raw)
            mod = top_module(src, p)
            graph.setdefault(mod, set())
            for t in use_targets(text):
                if t != mod and t not in ('self', 'super'):
                    graph[mod].add(t)
            if re.search(r'\bProblem\b', text):
                problem_users.setdefault(mod, []).append(os.path.relpath(p, src))
            for name, line, n in long_functions(text, a.max_fn_lines):
                longs.append((os.path.relpath(p, src), name, n))
    mods = sorted(m for m in graph if m not in ('lib', 'main', 'bin'))
    for m in graph:
        graph[m] = {t for t in graph[m] if t in graph}
    sub = {m: {t for t in graph[m] if t in mods} for m in mods}
    cycles = [c for c in tarjan(sub) if len(c) > 1]
    print(f'{len(mods)} top-level modules, {lines_total} lines in {src}')
    if a.graph:
        for m in mods: print(f'  {m} -> {", ".join(sorted(sub[m]))}')
    print(f'import cycles: {len(cycles)}' + ''.join(f'\n  {" <-> ".join(c)} ({len(c)} modules)' for c in cycles))
    print(f'functions over {a.max_fn_lines} lines: {len(longs)}' + ''.join(f'\n  {p}: {n} ({k} lines)' for p, n, k in longs))
    print('modules naming `Problem`: ' + ', '.join(sorted(problem_users)))
    below = sorted(m for m in problem_users if m in BELOW_SETUP)
    if below:
        print('modules below the set-up layer naming `Problem`: ' + ', '.join(below))
    if a.check and (cycles or longs or below):
        sys.exit(1)

if __name__ == '__main__':
    main()
