"""What the command lines of bag_play and bag_record share."""


def split_ros_args(argv):
    """``(own options, argv for rclpy)``: everything from ``--ros-args`` on is ROS's.

    Split by hand, not with rclpy's remove_ros_args, which would take a bare
    ``FROM:=TO`` (our --remap) for a deprecated global ROS remap rule.
    """
    ros_start = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    return argv[1:ros_start], argv[:1] + argv[ros_start:]


def add_domain_option(parser):
    """``--domain-id N``, as every entry point of the stack takes it (it wins over ROS_DOMAIN_ID)."""
    parser.add_argument('--domain-id', type=int, help='ROS domain, as ROS_DOMAIN_ID')


def with_domain(ros_argv, domain_id):
    """``ros_argv`` with ``--domain-id`` for ``catheter_common.entry.run`` (None: unchanged)."""
    if domain_id is None:
        return ros_argv
    return ros_argv[:1] + ['--domain-id', str(domain_id)] + ros_argv[1:]
