"""
Recording: rosbag2-compatible MCAP bags written and read without rosbag2.

:mod:`.schema` finds message definitions and type hashes in the installed interface
packages; :mod:`.bag` writes bags that ``ros2 bag``, Foxglove, ``mcap`` and ``rosbags``
read, survive SIGKILL up to the last chunk, and reads them back (also when truncated).
"""

from .bag import (
    bag_files,
    bag_metadata,
    bag_topics,
    BagMessage,
    BagWriter,
    decode_messages,
    DecodedBagMessage,
    dict_to_qos,
    INFINITE_DURATION,
    mcap_is_complete,
    normalize_qos,
    qos_from_list,
    qos_from_yaml,
    qos_profile_yaml,
    qos_to_dict,
    read_bag,
    ROSBAG2_VERSION,
    TopicInfo,
)
from .schema import (
    find_interface_file,
    find_msg_file,
    MessageType,
    MessageTypeError,
    parse_type_name,
    ros2msg_schema,
    type_hash,
)

__all__ = [
    'bag_files', 'bag_metadata', 'bag_topics', 'BagMessage', 'BagWriter', 'decode_messages',
    'DecodedBagMessage', 'dict_to_qos', 'find_interface_file', 'find_msg_file',
    'INFINITE_DURATION', 'mcap_is_complete', 'MessageType', 'MessageTypeError',
    'normalize_qos', 'parse_type_name', 'qos_from_list', 'qos_from_yaml', 'qos_profile_yaml',
    'qos_to_dict', 'read_bag', 'ROSBAG2_VERSION', 'ros2msg_schema', 'TopicInfo', 'type_hash',
]
