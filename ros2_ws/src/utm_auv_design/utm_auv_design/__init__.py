"""Controller design from the vehicle model (scipy): trim, linearisation, gains."""
