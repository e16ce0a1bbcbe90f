"""affordance_ros: detection and experimental validation of affordances (Kaiser and Asfour)."""

__version__ = "0.1.0"
