"""Golden vectors: frozen input frames and the reference's expected outputs, per case.

The data lives beside this file, in ``data/<case>/``, described by ``cases.toml`` and
documented in ``README.md``.  ``golden.commands`` generates and checks them.
"""
