"""
Reading any stage: composed world transforms (``hierusd xforms``), explanations op by op, our own
xformOp evaluation, traversal (``hierusd tree``), validation (``hierusd check``) and flattening
(``hierusd flatten``). L3.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
