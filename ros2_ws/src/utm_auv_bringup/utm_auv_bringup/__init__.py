"""Bring-up and study of the UTM-AUV graphs: launch files and the offline graph."""
