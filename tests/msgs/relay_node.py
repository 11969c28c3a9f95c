"""A relay process for tests: republishes ``<topic>`` on ``<topic>_echo``.

Usage: python relay_node.py <topic> <package/msg/Type>. Used to show that a
message type crosses between two processes intact.
"""

import importlib
import sys

import rclpy
from rclpy.executors import ExternalShutdownException


def main():
    topic, type_name = sys.argv[1], sys.argv[2]
    package, _, name = type_name.split('/')
    message_type = getattr(importlib.import_module(f'{package}.msg'), name)
    rclpy.init()
    node = rclpy.create_node('relay')
    echo = node.create_publisher(message_type, f'{topic}_echo', 10)
    node.create_subscription(message_type, topic, echo.publish, 10)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
