"""ROS 2 nodes of shaper_ros (rclpy is imported by the node modules only)."""

import os

# The tools and nodes do many small matrix operations; on a busy 2-core
# machine OpenBLAS's thread pool makes a 5x5 expm ~100x slower.  Only set
# when the user has not chosen, and only before numpy loads.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

# A node program interrupted while still importing exits quietly (startup).
from .startup import quiet_imports  # noqa: E402

quiet_imports()
