"""flywheel_hybrid: the flywheel hybrid CVT driveline of Serrarens (1998) as ROS 2 nodes.

``flywheel_hybrid.model`` and the modules ``params``, ``contract``, ``report``,
``calibration``, ``bench`` and ``recording`` import no ROS package; only
``flywheel_hybrid.nodes`` and ``flywheel_hybrid.launcher`` talk DDS.
"""
__version__ = "0.1.0"
