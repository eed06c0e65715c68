"""The methods: the registry (every method, its profiles and levers) and the loaders that build
a method's policy from its saved files."""
