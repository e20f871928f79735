"""
Many stages: the units of batch work, the orchestration over worker processes and Dask, inputs,
shards and reports (``hierusd turntable``). L4.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
