# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Start the plant simulator and the shaper, and optionally the recorder.

    ros2 launch shaper_ros shaper.launch.py
    ros2 launch shaper_ros shaper.launch.py namespace:=arm1 rate:=1000.0 \
        record:=true bag:=/tmp/run1

Arguments: ``namespace`` (all three nodes; their topics are relative, so
they follow it), ``params_file`` (the shaper's parameters, default the
package's config/shaper.yaml), ``sim_params_file`` (the simulator's),
``rate`` (publish rate of both streams, Hz), ``record`` (start
shaper_recorder too) and ``bag`` (its output directory; empty: a dated
name in the working directory).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    """Return the launch description."""
    config = os.path.join(get_package_share_directory('shaper_ros'),
                          'config')
    namespace = LaunchConfiguration('namespace')
    rate = ParameterValue(LaunchConfiguration('rate'), value_type=float)
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node'),
        DeclareLaunchArgument(
            'params_file', default_value=os.path.join(config, 'shaper.yaml'),
            description="the shaper's parameters (a ROS 2 params file)"),
        DeclareLaunchArgument(
            'sim_params_file',
            default_value=os.path.join(config, 'plant_simulator.yaml'),
            description="the simulator's parameters"),
        DeclareLaunchArgument('rate', default_value='500.0',
                              description='publish rate of force and '
                                          'joint_states (Hz)'),
        DeclareLaunchArgument('record', default_value='false',
                              description='also start shaper_recorder'),
        DeclareLaunchArgument('bag', default_value='',
                              description="the recorder's output directory"),
        Node(package='shaper_ros', executable='plant_simulator',
             namespace=namespace, output='screen',
             parameters=[LaunchConfiguration('sim_params_file'),
                         {'publish_rate': rate}]),
        Node(package='shaper_ros', executable='shaper_node',
             namespace=namespace, output='screen',
             parameters=[LaunchConfiguration('params_file'),
                         {'publish_rate': rate}]),
        Node(package='shaper_ros', executable='shaper_recorder',
             namespace=namespace, output='screen',
             condition=IfCondition(LaunchConfiguration('record')),
             parameters=[{'output': LaunchConfiguration('bag')}]),
    ])
