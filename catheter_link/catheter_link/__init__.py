"""The operator link: an operator host and the robot joined over Zenoh with mutual TLS."""
