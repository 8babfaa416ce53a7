"""
shaper-demo: the README's main job.

For now it reproduces the paper's section 6 offline (designs, Figures 3-9,
Table 1) into ``./demo_output``; the ROS pipeline joins it when the nodes
exist.
"""

import sys

from . import reproduce


def main(argv=None) -> int:
    """Run the demo."""
    args = list(sys.argv[1:] if argv is None else argv)
    if '--out' not in args:
        args += ['--out', 'demo_output']
    return reproduce.main(args)


if __name__ == '__main__':
    sys.exit(main())
