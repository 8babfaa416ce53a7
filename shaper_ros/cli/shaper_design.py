"""
shaper-design: design a shaped force profile from a YAML spec.

Writes ``OUT/NAME.csv`` (time, force), ``OUT/NAME_lp.csv`` (the LP's
profile before post-processing) and ``OUT/NAME_report.yaml``; with
``--plot`` also ``OUT/NAME.png``; with ``--json`` prints one JSON object on
stdout.  Progress goes to stderr.  Exit status: 0 designed, 1 infeasible or
solver trouble (the report says which), 2 bad spec or arguments.
"""

import argparse
from pathlib import Path
import sys

from .output import dump_json, guarded, output_directory, Progress
from ..design import design_profile, load_spec


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-design',
        description='Design a time-optimal, robust or minimax shaped force '
                    'profile by linear programming.')
    p.add_argument('spec', help='design spec (YAML)')
    p.add_argument('--out', default='.', help='output directory '
                   '(default: current directory)')
    p.add_argument('--json', action='store_true',
                   help='print the design report as one JSON object')
    p.add_argument('--plot', action='store_true',
                   help='also write NAME.png (force, response, energy)')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    return p


def write_outputs(result, out: Path) -> dict:
    """Write the profile CSVs and the YAML report; return the file map."""
    import yaml
    out.mkdir(parents=True, exist_ok=True)
    name = result.spec.name
    files = {}
    if result.ok:
        files['profile'] = str(out / f'{name}.csv')
        result.profile.to_csv(files['profile'])
        files['lp_profile'] = str(out / f'{name}_lp.csv')
        result.raw_profile.to_csv(files['lp_profile'])
    files['report'] = str(out / f'{name}_report.yaml')
    report = {'result': result.to_dict(), 'files': dict(files),
              'spec': result.spec.to_dict()}
    Path(files['report']).write_text(yaml.safe_dump(report, sort_keys=False))
    return files


@guarded
def main(argv=None) -> int:
    """
    Run shaper-design.

    Exit 0 designed, 1 not designed or a run-time failure, 2 a bad spec or
    bad arguments (one line on stderr, never a traceback).
    """
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    spec = load_spec(args.spec)
    name = spec.name
    out = output_directory(args.out, files=(
        f'{name}.csv', f'{name}_lp.csv', f'{name}_report.yaml',
        f'{name}.png', f'{name}_range.png'))
    say(f'{name}: {spec.design.method} design, N = {spec.design.intervals}')
    result = design_profile(spec, progress=say)
    files = write_outputs(result, out)
    if args.plot and result.ok:
        from ..plots import plot_design
        files['plot'] = str(plot_design(result, out / f'{name}.png'))
        from ..plots import plot_range_check
        ranged = plot_range_check(result, out / f'{name}_range.png')
        if ranged is not None:
            files['range_plot'] = str(ranged)
    say(f'{result.status}: {result.message}')
    for key, path in files.items():
        say(f'wrote {key}: {path}')
    if args.json:
        dump_json({**result.to_dict(), 'files': files})
    return 0 if result.ok else 1


if __name__ == '__main__':
    sys.exit(main())
