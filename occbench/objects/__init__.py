"""Object libraries: the provider protocol, the registry of providers, the built-in library."""
