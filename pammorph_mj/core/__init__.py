"""Foundation: errors, input validation, unit conversions and the data-file loader.

Imports nothing else of the package; every other layer may import it.
"""
