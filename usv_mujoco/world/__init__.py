"""The world around the vessel: obstacle traffic on A* routes, ORCA, sensing and tracking."""
