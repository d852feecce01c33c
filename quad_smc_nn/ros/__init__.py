"""What the ROS adapters share: topics, the wire codec, messages, parameters, runtime."""
