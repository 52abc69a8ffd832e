"""The version of hexbridge, in a module of its own so that the layers can name it
without importing the root package (whose API names load hexbridge.api)."""

__version__ = "0.1.0"
