"""
Interactive posing (``hierusd poser``): the session, its 127.0.0.1 HTTP server and the page. L4.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
