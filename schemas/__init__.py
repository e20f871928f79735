"""Data package: the USD codeless schema plugin and the JSON Schemas of hierusd's input files."""
