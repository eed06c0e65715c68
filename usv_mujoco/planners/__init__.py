"""Classical planners that drive the vessel through the same suite tasks as the learners."""
