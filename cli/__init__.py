"""The rbvk command line (installed as ``rbvk.cli``; entry point ``rbvk.cli.main:main``)."""
