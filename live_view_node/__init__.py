"""live_view_node: the running graph in Foxglove (docs/live.md)."""
