"""Example scenario files (TOML), shipped as package data; see :func:`comparisons.scenarios.load_scenario`."""
