"""Reads the eval-return curves back out of a committed Figure 1 SVG (docs/figure1.svg).

Why: the runs behind the figure of 2026-12-17 07:32 UTC were lost with their machine; the
SVG is what remains of their curves. `mosaud figure` draws each panel's mean line as
polyline segments in pixel coordinates: y = 465 px is 0 tasks and 89 px is 4 (9.4 px per
0.1 task), x steps 5,000 env steps per point. An eval return is a mean over 10 episodes, so
a multiple of 0.1, and a mean over 3 seeds a multiple of 1/30 (3.13 px); plotters rounds
each point to a whole pixel, so the nearest multiple of 1/30 is the value. The script
fails if a point lies more than 1 px from one.

Usage: .venv/bin/python docs/log/recover_figure1_curves.py docs/figure1.svg
Prints, per panel and method, the returns at env steps 0, 5,000, 10,000, ...
"""

import re
import sys

COLOURS = {"#1F77B4": "supe", "#FF7F0E": "mosaud"}
Y_ZERO, Y_FOUR = 465.0, 89.0
PX_PER_TASK = (Y_ZERO - Y_FOUR) / 4.0


def panels(svg: str):
    """(title, text of the panel) for each panel, split at the bold panel titles."""
    parts = re.split(r'font-weight="bold">\s*([a-z-]+)\s*</text>', svg)
    return list(zip(parts[1::2], parts[2::2]))


def mean_line(panel: str, colour: str):
    """The points of the method's 3-px mean line, in drawing order."""
    segs = re.findall(rf'stroke="{colour}" stroke-width="3" points="(\d+),(\d+) (\d+),(\d+) "', panel)
    points = []
    for x0, y0, x1, y1 in segs:
        if max(int(y0), int(y1)) > Y_ZERO:
            continue  # the legend's sample line, below the plot area
        if not points:
            points.append((int(x0), int(y0)))
        assert points[-1] == (int(x0), int(y0)), "segments do not chain"
        points.append((int(x1), int(y1)))
    return points


def decode(y: int) -> float:
    tasks = (Y_ZERO - y) / PX_PER_TASK
    k = round(tasks * 30)
    off_px = abs(tasks * 30 - k) * PX_PER_TASK / 30
    assert off_px <= 1.0, f"y = {y} px is {off_px:.2f} px from a multiple of 1/30 task"
    return k / 30


def main(path: str):
    svg = open(path, encoding="utf-8").read()
    for title, panel in panels(svg):
        for colour, method in COLOURS.items():
            line = mean_line(panel, colour)
            if line:
                returns = [decode(y) for _, y in line]
                steps = [5000 * i for i in range(len(returns))]
                print(f"{title} / {method}: " + ", ".join(f"{s}:{r:.2f}" for s, r in zip(steps, returns)))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/figure1.svg")
