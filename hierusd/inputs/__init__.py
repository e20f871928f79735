"""
Users' documents read into frozen values: symbol/instance tables, model files, JSON documents checked
against ``hierusd/schemas``. L1: no pxr.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
