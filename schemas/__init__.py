"""The store's SQL DDL (``*.sql`` beside this file), shipped as package data.

Read with ``importlib.resources.files("exopareto.schemas")`` (see ``exopareto.store.schema``).
The files are the public contract documented in docs/store.md.
"""
