"""utm_auv_control."""
