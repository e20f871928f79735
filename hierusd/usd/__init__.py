"""
The pxr boundary every stage user shares: opening, creating and saving stages, the one numpy <-> Gf
crossing, and the registration of hierusd's codeless schemas. L3.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
