"""
shaper-replay: republish a recorded bag with its timing and QoS.

``shaper-replay BAG [--rate R] [--topics T ...] [--start S] [--duration D]
[--loop]`` publishes every
message of the bag (CDR bytes as recorded) on its topic, at its recorded
log time scaled by 1/R from the start, with the QoS the original publishers
offered (latched topics stay latched).  A recorded force profile can so
drive a fresh simulator.  A damaged or cut bag plays what could be read
(``note:`` lines say what was not); topics whose type is not installed are
left out.  Exit status: 0 played, 1 nothing to play or not a readable bag,
2 bad usage.
"""

import argparse
import math
import os
import sys
import time

from .output import cut, fail, guarded, Progress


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
    p.add_argument('--subscribers', type=int, default=1,
                   help='subscribers every topic must have before playing '
                        '(up to --wait s; default 1): the simulator and a '
                        'recorder are 2')
    p.add_argument('--quiet', action='store_true')
    return p


def _bad_option(args) -> str | None:
    """Return why an option value is unusable, or None."""
    def fine(value, low=0.0):
        return value is None or (math.isfinite(value) and low <= value <= 1e9)
    if not (fine(args.rate) and args.rate > 0):
        return f'--rate: expected a positive factor, got {args.rate}'
    if not 0 <= args.subscribers <= 1000:
        return f'--subscribers: expected 0..1000, got {args.subscribers}'
    for name in ('start', 'duration', 'wait'):
        if not fine(getattr(args, name)):
            return (f'--{name}: expected seconds in 0..1e9, got '
                    f'{getattr(args, name)}')
    return None


def _publishable(infos: dict, wanted: set | None, read) -> dict:
    """Return topic -> (message class, QoS dict) of the topics that can be played."""
    from ..interface import message_class
    from ..recording import dict_to_qos, find_msg_file, MessageTypeError
    from ..recording import parse_type_name, qos_from_yaml
    out = {}
    for topic, info in infos.items():
        if wanted is not None and topic not in wanted:
            continue
        try:
            # a type the bag names is imported only if its interface is installed:
            # a hostile name must not import an arbitrary module
            find_msg_file(info.type_name)
            cls = message_class(parse_type_name(info.type_name).full)
        except (MessageTypeError, ImportError, AttributeError, ValueError) as exc:
            read.note(f'topic {topic}: type {cut(info.type_name, 60) or "(none)"!r} '
                      f'is not installed here ({cut(exc, 80)}): not played')
            continue
        try:
            qos = dict_to_qos((qos_from_yaml(info.offered_qos_profiles) or [{}])[0])
        except (ValueError, TypeError, KeyError) as exc:
            read.note(f'topic {topic}: recorded QoS unreadable ({cut(exc, 80)}): '
                      'default QoS')
            qos = dict_to_qos({})
        out[topic] = (cls, qos)
    return out


@guarded
def main(argv=None) -> int:
    """Run shaper-replay."""
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    bad = _bad_option(args)
    if bad:
        return fail(bad)
    from ..recording import (bag_topics, BagNotFoundError, BagReadError,
                             read_bag, ReadReport)
    read = ReadReport()
    try:
        infos = bag_topics(args.bag, report=read)
        wanted = None
        if args.topics:
            wanted = {t if t.startswith('/') else '/' + t for t in args.topics}
            missing = wanted - set(infos)
            if missing:
                return fail(f'--topics: not in the bag: {sorted(missing)} (it '
                            f'has {sorted(infos)})')
        playable = _publishable(infos, wanted, read)
        messages = sorted((m for m in read_bag(args.bag, set(playable),
                                               report=ReadReport())),
                          key=lambda m: m.log_time_ns)
    except BagNotFoundError as exc:
        return fail(str(exc), 2)
    except BagReadError as exc:
        return fail(str(exc), 1)
    for line in read.lines():
        say(f'note: {line}')
    if messages:
        begin = messages[0].log_time_ns + int(args.start * 1e9)
        end = begin + int(args.duration * 1e9) if args.duration else None
        messages = [m for m in messages if m.log_time_ns >= begin and
                    (end is None or m.log_time_ns <= end)]
    if not messages:
        return fail(f'{args.bag}: no messages to play', 1)
    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init()
    node = rclpy.create_node(f'shaper_replay_{os.getpid()}')
    pubs = {topic: node.create_publisher(cls, topic, qos)
            for topic, (cls, qos) in playable.items()}
    say(f'playing {len(messages)} messages on {sorted(pubs)} at x{args.rate:g}')
    try:
        # messages sent before a subscriber has matched are lost to it
        # (volatile topics): wait for them on every topic
        deadline = time.monotonic() + args.wait

        def lonely() -> list:
            return [t for t, p in pubs.items()
                    if p.get_subscription_count() < args.subscribers]

        while time.monotonic() < deadline and lonely():
            time.sleep(0.05)
        if lonely():
            say(f'fewer than {args.subscribers} subscriber(s) on '
                f'{lonely()} after {args.wait:g} s; playing anyway')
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
