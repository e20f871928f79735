"""
Turntables: one stage, N views on an orbit -- plans, frames, the camera overlay, golden checks. L4.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
