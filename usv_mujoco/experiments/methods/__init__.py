"""The methods: the registry (every method and its profiles), ``switches`` (the switches and
levers a profile sets, and why) and the loaders that build a method's policy from its saved
files."""
