"""The ``tauhil`` console command (see tauhil.cli)."""
