"""rosbag2 bags without rosbag2: the format, QoS, playback timing, bag_play and bag_record."""
