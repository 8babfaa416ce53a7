"""
Recording: rosbag2-compatible MCAP bags written and read without rosbag2.

:mod:`.schema` finds message definitions and type hashes in the installed interface
packages; :mod:`.qos` holds QoS profiles as plain data and their YAML; :mod:`.metadata`
the bag metadata (metadata.yaml and the ``rosbag2`` record); :mod:`.writer` writes bags
that ``ros2 bag``, Foxglove, ``mcap`` and ``rosbags`` read and that survive SIGKILL up to
the last chunk; :mod:`.reader` reads them back, also when truncated or damaged, with
:mod:`.scan` framing the records within bounds and noting in a :class:`ReadReport` where
reading stopped and what was skipped.  Nothing here imports rclpy at import time.
"""

from .metadata import ROSBAG2_VERSION
from .qos import dict_to_qos, INFINITE_DURATION, normalize_qos, qos_from_list
from .qos import qos_from_yaml, qos_profile_yaml, qos_to_dict
from .reader import bag_files, bag_metadata, bag_topics, BagMessage, decode_messages
from .reader import DecodedBagMessage, full_type_name, mcap_is_complete, read_bag
from .reader import TopicInfo
from .report import BagNotFoundError, BagReadError, ReadReport
from .schema import (
    find_interface_file,
    find_msg_file,
    MessageType,
    MessageTypeError,
    parse_type_name,
    ros2msg_schema,
    type_hash,
)
from .sink import BagWriteError
from .writer import BagWriter

__all__ = [
    'bag_files', 'bag_metadata', 'bag_topics', 'BagMessage', 'BagNotFoundError',
    'BagReadError', 'BagWriteError', 'BagWriter', 'decode_messages', 'DecodedBagMessage',
    'dict_to_qos', 'find_interface_file', 'find_msg_file', 'full_type_name',
    'INFINITE_DURATION', 'mcap_is_complete', 'MessageType', 'MessageTypeError',
    'normalize_qos', 'parse_type_name', 'qos_from_list', 'qos_from_yaml', 'qos_profile_yaml',
    'qos_to_dict', 'read_bag', 'ReadReport', 'ROSBAG2_VERSION', 'ros2msg_schema',
    'TopicInfo', 'type_hash',
]
