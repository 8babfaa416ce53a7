"""
shaper-analyze: figures of a recorded run beside their predictions.

``shaper-analyze BAG [--json] [--plot DIR]`` decodes a bag written by
``shaper_recorder`` (no ROS needed), finds the maneuvers, and prints for
each one the measured final time, max output, residual energy and settling
time beside the design module's prediction on the simulated plant.
"""

import argparse
import sys

from .output import dump_json, fail
from ..analysis import analyze, table
from ..plots import plot_analysis


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-analyze',
        description='Analyze a recorded shaper_ros run (MCAP bag).')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--json', action='store_true',
                   help='print the analysis as one JSON object')
    p.add_argument('--plot', metavar='DIR',
                   help='write a PNG per maneuver into DIR')
    return p


def main(argv=None) -> int:
    """Run shaper-analyze."""
    args = build_parser().parse_args(argv)
    try:
        result = analyze(args.bag)
    except (OSError, ValueError) as exc:
        return fail(f'{args.bag}: {exc}')
    files = plot_analysis(result, args.plot) if args.plot else []
    if args.json:
        dump_json({**result.to_dict(), 'plots': files})
    else:
        print(table(result))
        for note in result.notes:
            print(f'note: {note}')
        for f in files:
            print(f'plot: {f}')
    return 0 if result.maneuvers else 1


if __name__ == '__main__':
    sys.exit(main())
