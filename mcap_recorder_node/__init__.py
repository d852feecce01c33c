"""The MCAP recorder node: writes every topic of the graph to a rosbag2-layout bag."""
