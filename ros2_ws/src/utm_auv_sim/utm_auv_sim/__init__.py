"""utm_auv_sim."""
