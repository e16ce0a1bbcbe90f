"""The pilot's console: the graph served over the Foxglove WebSocket protocol (ROS-free parts)."""
