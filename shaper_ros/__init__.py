"""shaper_ros: LP-designed shaped force profiles for flexible structures."""

__version__ = '0.1.0'
