"""Command-line tools of shaper_ros (offline; no ROS needed)."""
