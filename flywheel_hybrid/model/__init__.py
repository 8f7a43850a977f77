"""ROS-free model core: physics, strategy, pedal map, driver, cycles and the batch runner."""
