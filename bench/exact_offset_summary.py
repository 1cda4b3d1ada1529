#!/usr/bin/env python3
"""Reads exact_offset_bench output (stdin) and prints the speed-up table of the exact inverse
offset over brute force at the same pitch (markdown), for bench/RESULTS.md."""
import re
import sys

rows = {}
for line in sys.stdin:
    m = re.match(r'(BM_\w+/[\d/]+)/iterations:1/real_time\s+([\d.]+) (ms|s)\s', line)
    if m:
        rows[m.group(1)] = float(m.group(2)) * (1000 if m.group(3) == 's' else 1)
parts, tools, pitches = ['bunny', 'gearwheel'], ['ball', 'flat', 'bull', 'vee', 'taperball'], [500, 200, 100, 50]
print('| part, tool | ' + ' | '.join(f'{p / 1000:g} mm' for p in pitches) + ' |')
print('|---' * (len(pitches) + 1) + '|')
for pi, part in enumerate(parts):
    for ti, tool in enumerate(tools):
        cells = []
        for um in pitches:
            a, b = rows.get(f'BM_Fast/{pi}/{ti}/{um}'), rows.get(f'BM_BruteForce/{pi}/{ti}/{um}')
            cells.append((f'{b / a:.0f}x' if b / a >= 10 else f'{b / a:.2g}x') + f' ({a:.0f} vs {b:.0f} ms)' if a and b else '-')
        print(f'| {part}, {tool} | ' + ' | '.join(cells) + ' |')
print()
print('| radius px | ' + ' | '.join(str(n) for n in (10, 20, 40, 80, 160, 200)) + ' |')
print('|---' * 7 + '|')
cells = []
for n in (10, 20, 40, 80, 160, 200):
    a, b = rows.get(f'BM_RadiusPx/{n}/0'), rows.get(f'BM_RadiusPx/{n}/1')
    cells.append(f'{a:.1f} vs {b:.1f} ms' if a and b else '-')
print('| exact vs brute force | ' + ' | '.join(cells) + ' |')
