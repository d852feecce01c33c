"""MCAP bags in rosbag2's layout: schemas, writer, reader, export, and the flight log."""
