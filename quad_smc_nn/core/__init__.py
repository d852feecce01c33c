"""
The library's pure core: model, plant, trajectories, controllers, offline flights.

numpy and math only: no rclpy, no files. Everything above imports from here.
"""
