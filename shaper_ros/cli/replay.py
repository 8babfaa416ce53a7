"""
shaper-replay: republish a recorded bag with its timing and QoS.

``shaper-replay BAG [--rate R] [--topics T ...] [--start S] [--duration D]
[--loop]`` publishes every
message of the bag (CDR bytes as recorded) on its topic, at its recorded
log time scaled by 1/R from the start, with the QoS the original publishers
offered (latched topics stay latched).  A recorded force profile can so
drive a fresh simulator.
"""

import argparse
import os
import sys
import time

from .output import fail, Progress


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-replay',
        description='Republish a recorded shaper_ros bag with its timing.')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0,
                   help='playback speed factor (default 1)')
    p.add_argument('--topics', nargs='+', help='only these topics')
    p.add_argument('--start', type=float, default=0.0,
                   help='skip to this many seconds after the first message')
    p.add_argument('--duration', type=float,
                   help='play only this many seconds (recorded time)')
    p.add_argument('--loop', action='store_true', help='play again and again')
    p.add_argument('--wait', type=float, default=5.0,
                   help='wait up to this many seconds for every topic to have '
                        'a subscriber before playing (default 5)')
    p.add_argument('--quiet', action='store_true')
    return p


def main(argv=None) -> int:
    """Run shaper-replay."""
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    if not args.rate > 0:
        return fail(f'--rate: expected a positive factor, got {args.rate}')
    from ..recording import bag_topics, dict_to_qos, qos_from_yaml, read_bag
    try:
        infos = bag_topics(args.bag)
    except (OSError, ValueError) as exc:
        return fail(f'{args.bag}: {exc}')
    wanted = None
    if args.topics:
        wanted = {t if t.startswith('/') else '/' + t for t in args.topics}
        missing = wanted - set(infos)
        if missing:
            return fail(f'--topics: not in the bag: {sorted(missing)} (it '
                        f'has {sorted(infos)})')
    messages = sorted(read_bag(args.bag, wanted), key=lambda m: m.log_time_ns)
    if messages:
        begin = messages[0].log_time_ns + int(args.start * 1e9)
        end = begin + int(args.duration * 1e9) if args.duration else None
        messages = [m for m in messages if m.log_time_ns >= begin and
                    (end is None or m.log_time_ns <= end)]
    if not messages:
        return fail(f'{args.bag}: no messages to play')
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from ..interface import message_class
    rclpy.init()
    node = rclpy.create_node(f'shaper_replay_{os.getpid()}')
    pubs = {}
    for topic, info in infos.items():
        if wanted is not None and topic not in wanted:
            continue
        offered = qos_from_yaml(info.offered_qos_profiles) or [{}]
        pubs[topic] = node.create_publisher(
            message_class(info.type_name), topic, dict_to_qos(offered[0]))
    say(f'playing {len(messages)} messages on {sorted(pubs)} at x{args.rate:g}')
    try:
        # messages sent before a subscriber has matched are lost (volatile
        # topics): wait for one on every topic
        deadline = time.monotonic() + args.wait
        while time.monotonic() < deadline and not all(
                p.get_subscription_count() for p in pubs.values()):
            time.sleep(0.05)
        lonely = [t for t, p in pubs.items() if not p.get_subscription_count()]
        if lonely:
            say(f'no subscriber yet on {lonely}; playing anyway')
        time.sleep(0.3)                     # the match completes both ways
        while True:
            t0_bag = messages[0].log_time_ns
            t0 = time.monotonic()
            for m in messages:
                due = t0 + (m.log_time_ns - t0_bag) * 1e-9 / args.rate
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                pubs[m.topic].publish(m.data)
            if not args.loop:
                break
        time.sleep(0.5)                     # let the last ones out
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    say('done')
    return 0


if __name__ == '__main__':
    sys.exit(main())
