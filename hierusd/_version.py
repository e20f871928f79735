"""The package version: one home, read by the package face and every module that records it. L0."""
__version__ = "0.1.0"
