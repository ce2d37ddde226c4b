"""utm_auv_guidance."""
