"""
One stage to one image: the stage walk that makes a DrawList, and ``render_stage`` (``hierusd render``). L3.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
