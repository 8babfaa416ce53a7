"""Install shaper_ros (ament_python package; also plain pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'shaper_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages',
         ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.*')),
    ],
    python_requires='>=3.10',
    # The ROS 2 wheels are not listed here: in a ROS workspace rclpy comes
    # from apt without pip metadata, and console-script wrappers that check
    # requirements would then fail under `ros2 run`.  Plain pip installs
    # get them from the `ros` extra.
    install_requires=['setuptools', 'numpy', 'scipy', 'pyyaml', 'highspy',
                      'mcap', 'mcap-ros2-support', 'matplotlib'],
    extras_require={
        'ros': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces'],
        'test': ['pytest', 'hypothesis', 'rosbags',
                 'ros-ament-flake8==0.17.3', 'ros-ament-pep257==0.17.3',
                 'pydocstyle', 'flake8-blind-except', 'flake8-builtins',
                 'flake8-class-newline', 'flake8-comprehensions',
                 'flake8-deprecated', 'flake8-docstrings',
                 'flake8-import-order', 'flake8-quotes', 'colcon-core',
                 'colcon-ros', 'colcon-python-setup-py'],
    },
    zip_safe=True,
    maintainer='shaper_ros maintainers',
    maintainer_email='maintainers@users.noreply.shaperros.example',
    description='LP-designed shaped force profiles for flexible structures, '
                'with ROS 2 nodes and MCAP recording.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'shaper-design = shaper_ros.cli.shaper_design:main',
            'shaper-reproduce = shaper_ros.cli.reproduce:main',
            'shaper-bench = shaper_ros.bench.design_bench:main',
            'shaper-demo = shaper_ros.cli.demo:main',
            'shaper-bench-timer = shaper_ros.bench.timer_bench:main',
            'shaper-bench-recorder = shaper_ros.bench.recorder_bench:main',
            'shaper-bench-soak = shaper_ros.bench.soak_bench:main',
            'shaper-bench-delivery = shaper_ros.bench.delivery_bench:main',
            'shaper-analyze = shaper_ros.cli.analyze:main',
            'shaper-replay = shaper_ros.cli.replay:main',
            'shaper_recorder = shaper_ros.nodes.recorder:main',
            'shaper_node = shaper_ros.nodes.shaper_node:main',
            'plant_simulator = shaper_ros.nodes.plant_simulator:main',
        ],
    },
)
