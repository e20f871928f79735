"""
Writing stages: symbols, copy/instance/reference clones, tables to stages and back, hierarchical
and articulated models, poses and animation. L3.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
