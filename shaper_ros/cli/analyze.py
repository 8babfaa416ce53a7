"""
shaper-analyze: figures of a recorded run beside their predictions.

``shaper-analyze BAG [--json] [--plot DIR]`` decodes a bag written by
``shaper_recorder`` (no ROS needed), finds the maneuvers, and prints for
each one the measured final time, max output, residual energy and settling
time beside the design module's prediction on the simulated plant, then a
``note:`` line for everything left out (where a damaged or cut bag stopped
being read, messages skipped per topic and why).  Exit status: 0 analyzed,
1 no maneuver could be analyzed or the file is not a readable bag, 2 bad
usage (no bag at that path).
"""

import argparse
import sys

from .output import dump_json, fail, guarded, output_directory, table
from ..analysis import analyze
from ..plots import plot_analysis
from ..recording import BagNotFoundError, BagReadError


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


@guarded
def main(argv=None) -> int:
    """Run shaper-analyze."""
    args = build_parser().parse_args(argv)
    if args.plot:
        output_directory(args.plot, '--plot')
    try:
        result = analyze(args.bag)
    except BagNotFoundError as exc:         # no bag there: the argument is wrong
        return fail(str(exc), 2)
    except BagReadError as exc:             # not MCAP, not readable
        return fail(str(exc), 1)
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
