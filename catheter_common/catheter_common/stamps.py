"""Header stamps (builtin_interfaces/Time) as numbers; no rclpy."""


def stamp_seconds(stamp) -> float:
    """A stamp in s (float: about 0.2 us apart at today's epoch times)."""
    return stamp.sec + 1e-9 * stamp.nanosec
