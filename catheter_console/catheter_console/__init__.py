"""The operator's console in a browser: a ROS node serving a live page over HTTP and a websocket."""
